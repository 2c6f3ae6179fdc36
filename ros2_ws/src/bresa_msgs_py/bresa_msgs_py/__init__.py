"""The Bresa graph's contract: topic names, QoS profiles and conversions on standard ROS 2 interfaces.

Only this package (and the `*_node.py` modules) may import rclpy or message types; the modules here
that do so import them lazily, so that pure code can use the names without a ROS installation.
"""
