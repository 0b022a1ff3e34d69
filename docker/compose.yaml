# The rig spread over containers: one service per node of the default graph
# (src/twomass_bringup/twomass_bringup/graphs/default.yaml) for the run `twomass demo`
# makes (closed_loop on the rig preset, nn_ff_opt fed back, kalman beside it, lockstep),
# a recorder with a volume for bags, and a launch service that starts the run.
# Parameters are those the launcher plans for that run (twomass_bringup.graph.plan);
# tests/test_docker.py checks that they agree. How to run it and what is missing for
# several machines: docs/docker.md.
#
#   docker compose -f docker/compose.yaml up --build
#   RUN=run2 docker compose -f docker/compose.yaml up      # each run needs a new bag name

x-node: &node
  image: twomass:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  networks: [rig]
  environment: &dds
    # DDS finds the other containers over the compose network (multicast discovery on
    # the bridge), on one domain of the rig's own.
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    # Containers share no /dev/shm: Fast DDS must not pick shared memory between them.
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4
  init: true  # SIGINT/SIGTERM reach the node: it closes cleanly (the recorder its bag)

services:
  plant:
    <<: *node
    # Waits with running = false until the launch service sets it; ends after the run.
    # recorder_window: the recorder is part of the lockstep loop, the plant waits for it.
    command: [twomass-plant, --ros-args, -r, "__node:=plant",
              -p, "scenario:=closed_loop", -p, "preset:=rig", -p, "mode:=lockstep",
              -p, "rate:=0.0", -p, "keep_running:=false", -p, "recorder_window:=400"]

  reference:
    <<: *node
    command: [twomass-reference, --ros-args, -r, "__node:=reference",
              -p, "scenario:=closed_loop", -p, "Ts:=0.001", -p, "mode:=lockstep",
              -p, "use_sim_time:=true"]

  controller:
    <<: *node
    command: [twomass-controller, --ros-args, -r, "__node:=controller",
              -p, "scenario:=closed_loop", -p, "feedback:=nn_ff_opt", -p, "mode:=lockstep",
              -p, "w0:=40.0", -p, "xi:=0.7", -p, "T1:=0.203", -p, "T2:=0.203",
              -p, "Tc:=0.0026", -p, "Ts:=0.001", -p, "me_max:=3.0", -p, "Tt:=0.0",
              -p, "use_sim_time:=true"]

  estimator_nn_ff_opt:
    <<: *node
    command: [twomass-estimator, --ros-args, -r, "__node:=estimator_nn_ff_opt",
              -p, "estimator:=nn_ff_opt", -p, "preset:=rig", -p, "Ts:=0.001",
              -p, "mode:=lockstep", -p, "use_sim_time:=true"]

  estimator_kalman:
    <<: *node
    command: [twomass-estimator, --ros-args, -r, "__node:=estimator_kalman",
              -p, "estimator:=kalman", -p, "preset:=rig", -p, "Ts:=0.001",
              -p, "mode:=lockstep", -p, "use_sim_time:=true"]

  recorder:
    <<: *node
    command: [twomass-recorder, --ros-args, -r, "__node:=recorder",
              -p, "output:=/bags/${RUN:-demo}", -p, "storage:=mcap",
              -p, "topics:=['/twomass/run_info', '/twomass/reference', '/twomass/measurement', '/twomass/state', '/twomass/command', '/twomass/events', '/twomass/estimate/nn_ff_opt', '/twomass/estimate/kalman']",
              -p, "topic_prefixes:=['/twomass/estimate/']", -p, "use_sim_time:=true"]
    volumes:
      - ./bags:/bags  # the recorded bags, on the host beside this file

  launch:
    <<: *node
    # The launcher's coordination without starting nodes of its own: wait until every
    # node of the graph is up, then start the run by setting the plant's `running`.
    # TODO (docs/docker.md): one `twomass launch --nodes NAME` per service instead, the
    # plant's coordinating: it checks every connection, publishes /twomass/run_info and
    # watches the run.
    depends_on: [plant, reference, controller, estimator_nn_ff_opt, estimator_kalman,
                 recorder]
    command:
      - sh
      - -c
      - |
        for i in $$(seq 120); do
          n=$$(twomass node list | grep -cxE '/(plant|reference|controller|estimator_nn_ff_opt|estimator_kalman|recorder)')
          [ "$$n" -eq 6 ] && break
          sleep 1
        done
        [ "$$n" -eq 6 ] || { echo "launch: only $$n of 6 nodes came up" >&2; exit 1; }
        sleep 2  # let every subscription match before the first sample
        twomass param set /plant running true

networks:
  rig:
    driver: bridge  # user-defined: containers reach each other by name and by multicast
