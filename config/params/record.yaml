# Parameters of `star-record` (node recorder) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-record --ros-args
# --params-file config/params/record.yaml (edit a copy); -p NAME:=VALUE after it wins.
recorder:
  ros__parameters:
    chunk_crc: false                                 # CRC every chunk (star-recover verifies them)
    chunk_size_mb: 4.0                               # MCAP chunk size
    compression: none                                # MCAP chunk compression: none, lz4 or zstd
    config_file: ''                                  # recorder.yaml to read ('': config/recorder.yaml)
    direct_io: true                                  # write the episode file past the page cache (O_DIRECT) where possible
    episode_prefix: ''                               # episode directory name prefix ('': the task)
    flush_period_s: 0.5                              # a chunk goes to the OS at least this often (crash loss bound)
    fsync: false                                     # also fsync each flushed chunk (survives power loss)
    max_clock_offset_s: 300.0                        # refuse a start while a stream is stamped this far off the node's clock (<= 0: no check)
    min_free_space_mb: 1024.0                        # refuse to start an episode on a disk with less free space
    operator: ''                                     # operator name written into each episode
    output_dir: ~/star_episodes                      # directory the episodes are written to
    queue_max_mb: 1024.0                             # writer queue bound; beyond it messages are dropped and counted
    services.queue_depth: 100                        # requests a service holds while answering one (a burst up to it is answered)
    services.recorder.discard: /recorder/discard_episode # service name of contract service recorder.discard
    services.recorder.start: /recorder/start_episode # service name of contract service recorder.start
    services.recorder.stop: /recorder/stop_episode   # service name of contract service recorder.stop
    stream_executor: taker                           # taker: the recorder's own wait set (less CPU); node: rclpy's executor
    task: ''                                         # task name written into each episode
    topics.cmd_vel: /cmd_vel                         # topic of contract stream cmd_vel
    topics.episode.status: /star/episode_status      # topic of contract stream episode.status
    topics.glove.left: /glove/left/joint_states      # topic of contract stream glove.left
    topics.glove.right: /glove/right/joint_states    # topic of contract stream glove.right
    topics.head_camera.image: /head_camera/image_raw # topic of contract stream head_camera.image
    topics.head_camera.info: /head_camera/camera_info # topic of contract stream head_camera.info
    topics.instruction: /star/instruction            # topic of contract stream instruction
    topics.joint_states: /joint_states               # topic of contract stream joint_states
    topics.left_arm.ee_command: /left_arm/ee_command # topic of contract stream left_arm.ee_command
    topics.left_arm.ee_pose: /left_arm/ee_pose       # topic of contract stream left_arm.ee_pose
    topics.left_hand.joint_command: /left_hand/joint_command # topic of contract stream left_hand.joint_command
    topics.left_hand.tactile: /left_hand/tactile     # topic of contract stream left_hand.tactile
    topics.left_wrist_camera.image: /left_wrist_camera/image_raw # topic of contract stream left_wrist_camera.image
    topics.left_wrist_camera.info: /left_wrist_camera/camera_info # topic of contract stream left_wrist_camera.info
    topics.paddle: /teleop/paddle                    # topic of contract stream paddle
    topics.right_arm.ee_command: /right_arm/ee_command # topic of contract stream right_arm.ee_command
    topics.right_arm.ee_pose: /right_arm/ee_pose     # topic of contract stream right_arm.ee_pose
    topics.right_hand.joint_command: /right_hand/joint_command # topic of contract stream right_hand.joint_command
    topics.right_hand.tactile: /right_hand/tactile   # topic of contract stream right_hand.tactile
    topics.right_wrist_camera.image: /right_wrist_camera/image_raw # topic of contract stream right_wrist_camera.image
    topics.right_wrist_camera.info: /right_wrist_camera/camera_info # topic of contract stream right_wrist_camera.info
    topics.tracker.left: /tracker/left/pose          # topic of contract stream tracker.left
    topics.tracker.right: /tracker/right/pose        # topic of contract stream tracker.right
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
