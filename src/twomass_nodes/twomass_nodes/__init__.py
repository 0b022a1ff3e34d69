"""The rclpy side of twomass_common: the only modules here that import rclpy.

``params`` declares node parameters from a config dataclass, ``qos`` holds the
contract's QoS profiles, ``executor`` spins nodes with the fast events executor and
ends them cleanly on SIGINT/SIGTERM, ``sample_node`` is the base of every sample node
(lockstep and real-time stepping; ``timing`` keeps the period statistics it reports on
/diagnostics), ``join`` gathers the inputs of one sample, ``wire`` reads and writes the
contract's JointState bytes, ``simtime`` lets a node's clock follow its samples.
``session``, ``paramclient`` and ``manage`` serve the command-line tools that reach a
running graph; ``host`` runs several sample nodes in one process; the other modules are
one node each.
"""
