# Parameters of `star-glove` (node star_glove_teleop) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-glove --ros-args
# --params-file config/params/glove.yaml (edit a copy); -p NAME:=VALUE after it wins.
star_glove_teleop:
  ros__parameters:
    config_file: ''                                  # teleop.yaml to read ('': config/teleop.yaml)
    engaged: false                                   # teleoperation engaged (set explicitly; the paddle's engage press toggles it)
    services.recorder.discard: /recorder/discard_episode # service name of contract service recorder.discard
    services.recorder.start: /recorder/start_episode # service name of contract service recorder.start
    services.recorder.stop: /recorder/stop_episode   # service name of contract service recorder.stop
    sides: [left, right]                             # hands to teleoperate
    topics.glove.left: /glove/left/joint_states      # topic of contract stream glove.left
    topics.glove.right: /glove/right/joint_states    # topic of contract stream glove.right
    topics.left_arm.ee_command: /left_arm/ee_command # topic of contract stream left_arm.ee_command
    topics.left_arm.ee_pose: /left_arm/ee_pose       # topic of contract stream left_arm.ee_pose
    topics.left_hand.joint_command: /left_hand/joint_command # topic of contract stream left_hand.joint_command
    topics.paddle: /teleop/paddle                    # topic of contract stream paddle
    topics.right_arm.ee_command: /right_arm/ee_command # topic of contract stream right_arm.ee_command
    topics.right_arm.ee_pose: /right_arm/ee_pose     # topic of contract stream right_arm.ee_pose
    topics.right_hand.joint_command: /right_hand/joint_command # topic of contract stream right_hand.joint_command
    topics.tracker.left: /tracker/left/pose          # topic of contract stream tracker.left
    topics.tracker.right: /tracker/right/pose        # topic of contract stream tracker.right
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
