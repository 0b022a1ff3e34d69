# The default graph with its critical path in one process (format: docs/graph.md).
# Lockstep is latency bound: each sample goes plant -> estimator -> controller ->
# plant, and a hop within one process under one events executor costs about a third
# of a hop between processes. The nodes keep their names, parameters and remappings;
# `process: loop` makes the launcher run them together in one `twomass-nodes`.
name: fast
namespace: ""
nodes:
  plant:
    executable: twomass-plant
    process: loop
  reference:
    executable: twomass-reference
    process: loop
  controller:
    executable: twomass-controller
    process: loop
  estimator_{estimator}:          # one per estimator of the run
    executable: twomass-estimator
    role: estimator
    feedback_process: loop        # the fed-back one joins the loop; the others run in
                                  # their own processes, on the other core
  recorder:                       # its own process: stopped last, after the others
    executable: twomass-recorder
    role: recorder
