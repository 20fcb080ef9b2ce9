"""slflc on ROS 2 (PX4's uXRCE-DDS topics): the environment rclpy needs, PX4's QoS, the px4_msgs
types and ROS 2 bags. The offboard node and the simulated vehicle that use them are in
:mod:`slflc.vehicle.ros2` (they reuse the vehicle layer's loop and simulated autopilot, which sit
above this layer). Everything here imports rclpy and px4_msgs only when asked to."""
