# twomass in a container: the same two commands as on a fresh machine.
#   docker build -f docker/Dockerfile -t twomass .
#   docker run --rm twomass make test      (or: make demo)
# DDS stays on loopback inside the container (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && apt-get install -y --no-install-recommends build-essential make git \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /twomass
COPY . .
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    PYTHON=python3.11
RUN make venv
CMD ["make", "demo"]
