"""``star-ops``: the project's own operations without ros2cli (episodes, policy, sim, health,
bags), thin over rclpy and mcap; :mod:`.cli` is the command, the rest its ROS-free core."""
