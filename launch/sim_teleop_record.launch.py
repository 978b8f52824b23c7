"""Sim + glove teleoperation + recorder, every node on sim time (ROS 2 install only).

    ros2 launch launch/sim_teleop_record.launch.py output_dir:=/data/episodes task:=earbud_flipping

Then ``star-ops episode start`` / ``stop`` (or the paddle's buttons) records episodes; add
``star-replay --ros-args -p motion:=session -p use_sim_time:=true`` for inputs without a glove.
Written against launch_ros's documented API (launch_ros.actions.Node); the ``launch`` package
is not on PyPI, so tests/test_launch_files.py checks the executables and parameters it names
instead of running it.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    task = LaunchConfiguration("task")
    output_dir = LaunchConfiguration("output_dir")
    return LaunchDescription([
        DeclareLaunchArgument("task", default_value="earbud_flipping",
                              description="sim task (config/tasks)"),
        DeclareLaunchArgument("output_dir", default_value="~/star_episodes",
                              description="where the recorder writes episodes"),
        Node(package="star_sim_bridge", executable="sim", name="star_sim", output="screen",
             parameters=[{"task": task, "realtime": True}]),
        Node(package="star_teleop", executable="glove", name="star_glove_teleop",
             output="screen", parameters=[{"use_sim_time": True}]),
        Node(package="star_teleop", executable="record", name="recorder", output="screen",
             parameters=[{"use_sim_time": True, "output_dir": output_dir, "task": task}]),
    ])
