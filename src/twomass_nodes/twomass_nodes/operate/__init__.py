"""Operating the rig from Foxglove: what ``twomass view`` does beyond showing the topics.

One module per job: ``worker`` (a ROS node of its own in a thread, for calls that wait),
``access`` (who may change anything), ``params`` (every node's parameters), ``services``
(the estimator verbs and ``use``), ``graph`` (the connection graph), ``publish`` (a
client's speed setpoint), ``playback`` (the timeline of ``twomass bag play --view``) and
``listener`` (the SDK's callbacks, routed to them). docs/view.md describes the whole.
"""
