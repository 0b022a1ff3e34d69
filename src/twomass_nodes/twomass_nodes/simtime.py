"""Sim time without rclpy's /clock subscription: a node whose clock follows its samples."""

from __future__ import annotations

from rclpy.node import Node

__all__ = ["drop_clock_subscription"]


def drop_clock_subscription(node: Node) -> None:
    """Drop the /clock subscription that ``use_sim_time`` made; the node's clock stays ROS time.

    A node on sim time that reads t_k from its samples' stamps needs no /clock: one DDS
    delivery and one Python callback less per sample. rclpy (7.1) has no public call
    for this: a node's ``TimeSource`` is the private ``Node._time_source``, and its one
    public switch, ``ros_time_is_active``, turns ROS time off on the node's clocks
    together with the subscription. ``TimeSource.detach_node`` drops the subscription
    alone; it also stops following later changes of ``use_sim_time``.
    """
    node._time_source.detach_node()
