# Parameters of `star-expert` (node star_expert) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-expert --ros-args
# --params-file config/params/expert.yaml (edit a copy); -p NAME:=VALUE after it wins.
star_expert:
  ros__parameters:
    config_dir: ''                                   # directory of the experts' YAML files ('': config/experts)
    hold_s: 1.0                                      # hold the final pose this long after a plan ends
    lockstep.enabled: false                          # act on the episode's tick grid as the sim reaches each tick
    rate_hz: 30.0                                    # command rate
    topics.episode.status: /star/episode_status      # topic of contract stream episode.status
    topics.joint_states: /joint_states               # topic of contract stream joint_states
    topics.left_arm.ee_command: /left_arm/ee_command # topic of contract stream left_arm.ee_command
    topics.left_arm.ee_pose: /left_arm/ee_pose       # topic of contract stream left_arm.ee_pose
    topics.left_hand.joint_command: /left_hand/joint_command # topic of contract stream left_hand.joint_command
    topics.left_hand.tactile: /left_hand/tactile     # topic of contract stream left_hand.tactile
    topics.right_arm.ee_command: /right_arm/ee_command # topic of contract stream right_arm.ee_command
    topics.right_arm.ee_pose: /right_arm/ee_pose     # topic of contract stream right_arm.ee_pose
    topics.right_hand.joint_command: /right_hand/joint_command # topic of contract stream right_hand.joint_command
    topics.right_hand.tactile: /right_hand/tactile   # topic of contract stream right_hand.tactile
    topics.sim.objects: /sim/object_poses            # topic of contract stream sim.objects
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
    variation_scale: 1.0                             # scale of that variation (config/experts/variation.yaml; 0: the nominal plan)
    variation_seed: 0                                # seed of the per-episode variation of the scripted motions
