# The policy node (`ros2 run star_policy infer`, star_policy/infer_node.py). Node parameters of
# the same names override these defaults (e.g. -p replan_steps:=5 -p limits.max_ee_step_m:=0.01).
server: ''                 # ws://host:port of a star-serve running the model ('': in-process)
                           # (chunking and every safety check stay in this node)
rate_hz: 30.0              # commands per second (the dataset's rate; chunk step = 1 / rate_hz)
replan_steps: 25           # a new chunk is computed after this many steps of the last (1..50)
temporal_ensemble: false   # ACT's temporal ensembling over every chunk covering a tick
ensemble_decay: 0.01       # its weight exp(-decay * i), i = 0 the oldest chunk
rtc:                       # real-time chunking (Black et al. 2025), instead of the two above
  enabled: false           # each chunk continues the executing one: the steps played during the
                           # measured inference delay frozen, the overlap guided toward it
  max_guidance: 5.0        # the paper's beta: cap of the guidance weight
stats_period_s: 10.0       # log chunk timing and command counts this often (wall clock); 0: never
inference:
  num_steps: 10            # Euler steps of the flow (the paper: 10)
  seed: -1                 # noise seed per chunk: -1 random; >= 0 seed + chunk count (reproducible)
  device: cpu
  dtype: float32           # or bfloat16
  num_threads: 0           # torch intra-op threads; 0: every core but one (2 cores: 1, which
                           # bench/policy_node.py measured faster than 2 next to the camera traffic)
  mask_tactile: false      # hide every tactile token when sampling: a policy trained with touch,
                           # run without it (the paper's Tab. III "mask T"; star-eval --mask-tactile)
# Observation streams older than this (header stamp vs the node's clock) make the node hold the
# last command and stop computing chunks (the instruction is latched and never ages).
max_age_s:
  cameras: 0.2
  tactile: 0.2
  joint_states: 0.1
  ee_pose: 0.2
# Safety (star_policy/control/safety.py): per-tick limits on the commanded motion, and bounds
# beyond which a chunk is refused as garbage.
limits:
  max_ee_step_m: 0.02           # per tick and arm: 0.6 m/s at 30 Hz
  max_ee_step_rad: 0.1          # per tick and arm: ~170 deg/s
  max_joint_step_rad: 0.15      # per tick and hand joint: 4.5 rad/s
  max_chunk_offset_m: 1.0       # EE target farther than this from the current EE: refuse
                                # (the step limit allows 1.0 m over a 50-step chunk; at 0.5 a
                                # demonstrated hand-over reach, 0.52 m in 1.7 s, was refused)
  max_chunk_joint_offset_rad: 3.2
# Lockstep evaluation (star-eval --lockstep, its default): the sim waits for this node's permits
# on /star/lockstep/permit, so a trial's outcome does not depend on this computer's speed.
lockstep:
  enabled: false
  latency_s: 0.1                # a chunk counts as delivered this long (sim time) after its tick
  timeout_s: 30.0               # samples the sim announced missing this long: warn, go on
# The star-serve server (`server` set): a lost connection holds the robot like a stale stream and
# reconnects with exponential back-off.
remote:
  token: ''                     # the server's shared token ('': $STAR_SERVE_TOKEN, else none)
  timeout_s: 10.0               # connect / answer deadline; past it the connection is dropped
  reconnect_min_s: 0.5          # first reconnect delay after a failure, doubling ...
  reconnect_max_s: 8.0          # ... up to this
  startup_timeout_s: 60.0       # at start, wait this long for the server, then give up
