"""The STAR interface contract in code (docs/contract.md).

ROS-free modules (import without rclpy): ``errors``, ``paths``, ``rotations``, ``vectors``,
``taxels``. Message codecs (``image_codec``, ``tactile_codec``, ``joint_codec``,
``pose_codec``) need only the ROS message packages; ``qos`` and ``runtime`` need rclpy.
"""

__version__ = "0.1.0"
