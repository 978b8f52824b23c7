# Episode recorder (`ros2 run star_teleop record`) and dataset export (`ros2 run star_teleop export`).
# Topics are contract keys (star_msgs_py.contract.TOPICS); their names, types and QoS come from
# the contract, and `--ros-args -r old:=new` remaps them as for any node.
recorder:
  output_dir: ~/star_episodes        # each episode: <output_dir>/<name>/<name>_0.mcap + metadata.yaml
  episode_prefix: ""                 # episode name: <prefix or task or "episode">_<UTC time>
  topics:
    - head_camera/image
    - left_wrist_camera/image
    - right_wrist_camera/image
    - head_camera/info
    - left_wrist_camera/info
    - right_wrist_camera/info
    - left_hand/tactile
    - right_hand/tactile
    - joint_states
    - left_arm/ee_pose
    - right_arm/ee_pose
    - left_arm/ee_command
    - right_arm/ee_command
    - left_hand/joint_command
    - right_hand/joint_command
    - cmd_vel
    - instruction
    - episode/status                 # the sim's episode (task, seed, start, subtasks): star-export stores it
    - glove/left
    - glove/right
    - tracker/left
    - tracker/right
    - paddle
  compression: none                  # MCAP chunk compression: none | lz4 | zstd
  chunk_size_mb: 4.0                 # a chunk is written when it reaches this size ...
  flush_period_s: 0.5                # ... or this age: at most this much is lost to a kill -9
  fsync: false                       # also fsync at every flush (power-loss safety, costs I/O)
  chunk_crc: false                   # CRC32 per chunk (rosbag2's default is off): lets recover
                                     # detect corrupt chunks; ~10% of a core at full camera load
  direct_io: true                    # write past the page cache (O_DIRECT) where the file
                                     # system allows it: the kernel's page-cache copy cost
                                     # ~2.5 CPU ms per MB here; false: ordinary buffered writes
  queue_max_mb: 1024.0               # bounded hand-off to the writer thread (~6 s of full load)
  subscription_depth: 100            # DDS history per topic: ~3 s of camera frames of slack
  min_free_space_mb: 1024.0          # refuse to start an episode below this much free disk

export:
  image_size: [224, 224]             # [width, height] stored per camera (aspect kept, zero pad);
                                     # null stores native resolution. The MCAP keeps native.
  image_compression_level: 4         # HDF5 gzip (deflate) level for camera images, 0 = none
  # Max age (s) of the as-of sample at each 30 Hz tick; an older one fails the export loudly.
  max_age_s:
    head_camera/image: 0.1
    left_wrist_camera/image: 0.1
    right_wrist_camera/image: 0.1
    left_hand/tactile: 0.1
    right_hand/tactile: 0.1
    joint_states: 0.05
    left_arm/ee_pose: 0.1
    right_arm/ee_pose: 0.1
    left_arm/ee_command: 0.2
    right_arm/ee_command: 0.2
    left_hand/joint_command: 0.2
    right_hand/joint_command: 0.2
    instruction: .inf                # latched: the last instruction holds until replaced
