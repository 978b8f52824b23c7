"""Episode recording to rosbag2-compatible MCAP: message definitions, the rosbag2 conventions,
the episode writer, the recorder core (bounded queue + writer thread) and crash recovery.

Nothing here imports rclpy: the node shell (``star_teleop.record_node``) feeds serialized
messages in; these modules only see bytes, integers and plain dictionaries.
"""
