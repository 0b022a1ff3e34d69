# The rig as a graph of node processes (format: docs/graph.md).
# Copy this file, change it and pass it with `twomass launch --graph FILE`.
name: default
namespace: ""                     # for every node that does not set its own
nodes:
  plant:                          # drive, load machine, encoders; owns time in lockstep
    executable: twomass-plant     # console script in the venv, or a path
    role: plant                   # gets the run's scenario, preset and plant parameters
    parameters: {}                # extra ROS parameters, applied over the run's
  reference:                      # plays the scenario's w_ref
    executable: twomass-reference
  controller:                     # PI speed controller with k1, k2 feedbacks
    executable: twomass-controller
  estimator_{estimator}:          # one process per estimator of the run
    executable: twomass-estimator
    role: estimator
  recorder:                       # started only with --record BAG
    executable: twomass-recorder
    role: recorder
