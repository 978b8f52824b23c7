# Parameters of `star-infer` (node star_policy) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-infer --ros-args
# --params-file config/params/infer.yaml (edit a copy); -p NAME:=VALUE after it wins.
star_policy:
  ros__parameters:
    checkpoint: ''                                   # checkpoint directory made by star-train (or set replay_dataset)
    config_file: ''                                  # policy.yaml to read ('': config/policy.yaml); dotted settings override it
    enabled: true                                    # publish commands (false: hold; settable live)
    ensemble_decay: 0.01                             # its weight exp(-decay * i), i = 0 the oldest chunk
    inference.device: cpu                            # torch device of the model, e.g. cpu or cuda
    inference.dtype: float32                         # or bfloat16
    inference.mask_tactile: false                    # hide every tactile token when sampling: a policy trained with touch,
    inference.num_steps: 10                          # Euler steps of the flow (the paper: 10)
    inference.num_threads: 0                         # torch intra-op threads; 0: every core but one (2 cores: 1, which
    inference.seed: -1                               # noise seed per chunk: -1 random; >= 0 seed + chunk count (reproducible)
    limits.max_chunk_joint_offset_rad: 3.2           # hand joint target farther than this from the current joint: refuse the chunk
    limits.max_chunk_offset_m: 1.0                   # EE target farther than this from the current EE: refuse
    limits.max_ee_step_m: 0.02                       # per tick and arm: 0.6 m/s at 30 Hz
    limits.max_ee_step_rad: 0.1                      # per tick and arm: ~170 deg/s
    limits.max_joint_step_rad: 0.15                  # per tick and hand joint: 4.5 rad/s
    lockstep.enabled: false                          # answer the sim's lockstep holds with permits (star-eval)
    lockstep.latency_s: 0.1                          # a chunk counts as delivered this long (sim time) after its tick
    lockstep.timeout_s: 30.0                         # samples the sim announced missing this long: warn, go on
    max_age_s.cameras: 0.2                           # cameras older than this: hold and compute no chunk
    max_age_s.ee_pose: 0.2                           # ee_pose older than this: hold and compute no chunk
    max_age_s.joint_states: 0.1                      # joint_states older than this: hold and compute no chunk
    max_age_s.tactile: 0.2                           # tactile older than this: hold and compute no chunk
    rate_hz: 30.0                                    # commands per second (the dataset's rate; chunk step = 1 / rate_hz)
    remote.reconnect_max_s: 8.0                      # ... up to this
    remote.reconnect_min_s: 0.5                      # first reconnect delay after a failure, doubling ...
    remote.startup_timeout_s: 60.0                   # at start, wait this long for the server, then give up
    remote.timeout_s: 10.0                           # connect / answer deadline; past it the connection is dropped
    remote.token: ''                                 # the server's shared token ('': $STAR_SERVE_TOKEN, else none)
    replan_steps: 25                                 # a new chunk is computed after this many steps of the last (1..50)
    replay_dataset: ''                               # an exported sim dataset whose recorded actions are replayed
    rtc.enabled: false                               # each chunk continues the executing one: the steps played during the
    rtc.max_guidance: 5.0                            # the paper's beta: cap of the guidance weight
    server: ''                                       # ws://host:port of a star-serve running the model ('': in-process)
    stats_period_s: 10.0                             # log chunk timing and command counts this often (wall clock); 0: never
    temporal_ensemble: false                         # ACT's temporal ensembling over every chunk covering a tick
    topics.head_camera.image: /head_camera/image_raw # topic of contract stream head_camera.image
    topics.instruction: /star/instruction            # topic of contract stream instruction
    topics.joint_states: /joint_states               # topic of contract stream joint_states
    topics.left_arm.ee_command: /left_arm/ee_command # topic of contract stream left_arm.ee_command
    topics.left_arm.ee_pose: /left_arm/ee_pose       # topic of contract stream left_arm.ee_pose
    topics.left_hand.joint_command: /left_hand/joint_command # topic of contract stream left_hand.joint_command
    topics.left_hand.tactile: /left_hand/tactile     # topic of contract stream left_hand.tactile
    topics.left_wrist_camera.image: /left_wrist_camera/image_raw # topic of contract stream left_wrist_camera.image
    topics.right_arm.ee_command: /right_arm/ee_command # topic of contract stream right_arm.ee_command
    topics.right_arm.ee_pose: /right_arm/ee_pose     # topic of contract stream right_arm.ee_pose
    topics.right_hand.joint_command: /right_hand/joint_command # topic of contract stream right_hand.joint_command
    topics.right_hand.tactile: /right_hand/tactile   # topic of contract stream right_hand.tactile
    topics.right_wrist_camera.image: /right_wrist_camera/image_raw # topic of contract stream right_wrist_camera.image
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
