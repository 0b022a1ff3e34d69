"""The rclpy side of twomass_common: the only modules here that import rclpy.

``params`` declares node parameters from a config dataclass, ``qos`` holds the
contract's QoS profiles, ``executor`` spins a node with the fast events executor and
ends it cleanly on SIGINT/SIGTERM, ``node`` is the base of every sample node (lockstep
and real-time stepping, period statistics on /diagnostics), ``wire`` reads and writes
the contract's JointState bytes.
"""
