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

# The pinned requirements first, by the same make target as on a fresh machine (uv, then
# every requirement file, byte-compiled), in a layer of their own: a change of the
# sources does not download torch again.
COPY Makefile requirements.txt requirements-torch.txt requirements-dev.txt ./
RUN make deps && rm -rf /root/.cache/uv /root/.cache/pip

COPY . .
# The packages, editable and byte-compiled, by the same target (requirements are met).
RUN make venv
CMD ["make", "demo"]
