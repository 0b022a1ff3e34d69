"""The ROS-free closed loop: simulate into a bag, remake the shipped models."""
