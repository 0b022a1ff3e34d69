# twomass in a container: the same two commands as on a fresh machine, and the nodes of
# docker/compose.yaml (one container per node; docs/docker.md).
#   docker build -f docker/Dockerfile -t twomass .
#   docker run --rm twomass make test      (or: make demo)
# DDS stays on loopback inside a lone container (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
# compose.yaml sets SUBNET so that its containers find each other.
FROM python:3.11-slim-bookworm

# A C compiler for the plant and controller kernels; make for the two commands.
RUN apt-get update \
 && apt-get install -y --no-install-recommends build-essential make git \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /twomass
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    PYTHON=python3.11 \
    PATH=/twomass/.venv/bin:$PATH

# The pinned requirements first, exactly as `make venv` installs them, in a layer of
# their own: a change of the sources does not download torch again.
COPY requirements.txt requirements-dev.txt ./
RUN python3.11 -m venv .venv \
 && .venv/bin/python -m pip install -q --disable-pip-version-check --no-compile -r requirements.txt -r requirements-dev.txt

COPY . .
# The packages, editable, by the same target as on a fresh machine (requirements are met).
RUN make venv
CMD ["make", "demo"]
