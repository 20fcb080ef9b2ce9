"""slflc on PX4's ROS 2 topics (the uXRCE-DDS bridge): ``slflc ros2 fly`` (:mod:`.node`) and
``slflc sitl --ros2`` (:mod:`.sitl`).

They live in the vehicle layer, not in :mod:`slflc.integrations.ros2`, because they are the vehicle
layer's offboard loop and simulated autopilot on another transport (docs/layers.toml puts
integrations below vehicle); what is ROS 2 alone (discovery, QoS, the px4_msgs types, bags) is
in :mod:`slflc.integrations.ros2`. Importing this package imports neither rclpy nor px4_msgs.
"""
