# Parameters of `star-sim` (node star_sim) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-sim --ros-args
# --params-file config/params/sim.yaml (edit a copy); -p NAME:=VALUE after it wins.
star_sim:
  ros__parameters:
    config_file: ''                                  # sim.yaml to read ('': config/sim.yaml); the parameters below override it
    disturbance.enabled: false                       # send arms and hands off their targets in short windows (star-collect --disturb)
    disturbance.seed: 0                              # with the episode seed: the disturbance windows' draws
    lockstep.enabled: false                          # wait for the policy node's permits (star-eval)
    lockstep.timeout_s: 30.0                         # no permit for this long: warn once, run free
    realtime: true                                   # pace at real time; false: as fast as the CPU allows (others: use_sim_time)
    render_height: 224                               # camera height in pixels (0: native)
    render_width: 224                                # camera width in pixels (0: native)
    seed: 0                                          # episode seed (takes effect at the next /sim/reset)
    services.queue_depth: 100                        # requests a service holds while answering one (a burst up to it is answered)
    services.sim.reset: /sim/reset                   # service name of contract service sim.reset
    tactile_noise: true                              # add the tactile sensor noise model
    task: earbud_flipping                            # task of config/tasks (takes effect at the next /sim/reset)
    topics.clock: /clock                             # topic of contract stream clock
    topics.cmd_vel: /cmd_vel                         # topic of contract stream cmd_vel
    topics.episode.status: /star/episode_status      # topic of contract stream episode.status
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
    topics.right_arm.ee_command: /right_arm/ee_command # topic of contract stream right_arm.ee_command
    topics.right_arm.ee_pose: /right_arm/ee_pose     # topic of contract stream right_arm.ee_pose
    topics.right_hand.joint_command: /right_hand/joint_command # topic of contract stream right_hand.joint_command
    topics.right_hand.tactile: /right_hand/tactile   # topic of contract stream right_hand.tactile
    topics.right_wrist_camera.image: /right_wrist_camera/image_raw # topic of contract stream right_wrist_camera.image
    topics.right_wrist_camera.info: /right_wrist_camera/camera_info # topic of contract stream right_wrist_camera.info
    topics.sim.objects: /sim/object_poses            # topic of contract stream sim.objects
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
