"""Sim + policy node: a trained checkpoint drives the simulated robot (ROS 2 install only).

    ros2 launch launch/sim_policy.launch.py checkpoint:=runs/tiny/checkpoints/last task:=multi_object_grasping

The policy node follows sim time; ``star-ops policy disable`` / ``enable`` and ``star-ops sim
reset --seed N`` drive it. Written against launch_ros's documented API; checked by
tests/test_launch_files.py (the ``launch`` package is not on PyPI).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    task = LaunchConfiguration("task")
    return LaunchDescription([
        DeclareLaunchArgument("checkpoint", description="checkpoint directory (star-train)"),
        DeclareLaunchArgument("task", default_value="multi_object_grasping",
                              description="sim task (config/tasks)"),
        Node(package="star_sim_bridge", executable="sim", name="star_sim", output="screen",
             parameters=[{"task": task, "realtime": True}]),
        Node(package="star_policy", executable="infer", name="star_policy", output="screen",
             parameters=[{"use_sim_time": True,
                          "checkpoint": LaunchConfiguration("checkpoint")}]),
    ])
