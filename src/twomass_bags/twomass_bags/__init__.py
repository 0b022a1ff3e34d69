"""ROS-free rosbag2 I/O: reader, writers, codec, repair, info, export."""
