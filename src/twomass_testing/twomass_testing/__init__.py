"""A pytest plugin for tests over a running twomass graph (what launch_testing gives).

Fixtures: ``ros_domain`` (an isolated DDS domain), ``launch_graph`` and ``start_node``
(real processes, stopped and reaped after the test), ``ros_client`` (an rclpy node of
the test itself: parameters, services, and ``record`` of topics into arrays with
their stamps, with ``wait_for`` a condition on a stream). See docs/testing.md.
"""

from twomass_testing.processes import GraphProcess, NodeProcess
from twomass_testing.streams import RosClient, Stream

__all__ = ["GraphProcess", "NodeProcess", "RosClient", "Stream"]
