# Glove + tracker teleoperation (star_teleop glove node). Read by star_teleop.teleop_config.

glove:
  # The glove's URDF (below config/), wrist link and fingertip links; {side} / {finger} expand.
  urdf: glove/skeleton_glove_{side}.urdf
  wrist_link: "{side}_glove_wrist"
  tip_link: "{side}_glove_{finger}_tip"
  # Fingertip adjustment (the paper's "adjusting the fingertip positions of the glove URDF to
  # match the dexterous hands"): per finger, metres, in the glove fingertip frame (z along the
  # finger, x the pad normal); then every fingertip position is scaled about the wrist per hand.
  fingertip_offsets:
    thumb: [0.0, 0.0, 0.0]
    index: [0.0, 0.0, 0.0]
    middle: [0.0, 0.0, 0.0]
    ring: [0.0, 0.0, 0.0]
    little: [0.0, 0.0, 0.0]
  scale: {left: 1.0, right: 1.0}

retarget:
  # DexPilot's cost: 15 vectors (10 fingertip pairs, 5 wrist-to-fingertip), Huber norm.
  huber_delta: 0.03            # m
  finger_vector_weight: 1.0
  wrist_vector_weight: 15.0    # dex-retargeting 0.5.0's value (DexPilot: 1)
  # Orientation term: align robot fingertip frames with the glove's (z and x axes), per finger.
  # The opposed thumb cannot roll its pad without moving its tip: 0.1 turned it to a rolled
  # human thumb (7 deg left) but opened that pinch to 14 mm; 0.03 leaves 12 deg and 8 mm, and
  # every other motion's pinch and fingertips closer (bench/retarget.py).
  orientation_weights: {thumb: 0.03}
  temporal_weight: 3.0e-2      # lambda * |q - q_prev|^2 (dex-retargeting's norm_delta: 4e-3; at
                               # that, curled fingers' abduction flipped limit to limit on tracked motion)
  auto_close:                  # DexPilot's finger-close projection; the STAR paper disables it
    enabled: false
    project_dist: 0.03         # m: thumb-finger distance that starts a projection
    escape_dist: 0.05          # m: distance that releases it (hysteresis)
    pinch_distance: 1.0e-4     # m: projected thumb-finger target (eta1)
    spread_distance: 0.03      # m: target between two fingers both pinching (eta2)
    spread_project_dist: 0.03  # m
    pinch_weight: 200.0
    spread_weight: 400.0
  low_pass_alpha: null         # in (0, 1]: y += alpha (q - y) on the output; null = off
  max_iterations: 8            # Levenberg-Marquardt iterations per frame (warm-started)
  max_solve_time_s: 0.003      # per hand per frame; the best iterate so far is used after it
  step_tolerance: 1.0e-2       # rad: a smaller Gauss-Newton step is taken as the last one, unchecked
                               # (3e-3: 1.8-2.9 linearizations per frame, 1e-2: 1.03-2.3, loss +0.1 %)
  # Orientation never costs the grasp: its weight is scaled down, once per frame, until the rise
  # of the DexPilot vector loss it causes (predicted by the Gauss-Newton model) is at most this
  # share of that loss; null: no bound. At 0.015 the mean fingertip error stays within 8 % of
  # position-only on every bench motion (generated and the recorded human hand; unbounded: up
  # to +22 %) with 61-100 % of the unbounded thumb-orientation gain (bench/retarget.py).
  orientation_price: 0.015
  # The first frame after a reset or engage has no warm start: the best of a few start poses,
  # no pull towards the arbitrary previous pose, orientation ungated until the thumb's basin is
  # found, and this budget.
  cold_start_iterations: 60
  cold_start_time_s: 0.03
  glitches:                    # tracked fingertips that jump: held a frame, then slowed (retarget/glitches.py)
    enabled: true
    max_jump_m: 0.02           # per frame from the last accepted position (60 Hz: 1.2 m/s)
    max_held_frames: 1         # then followed at max_jump_m per frame until caught up

arm:
  # Calibration: pose of the tracker world in the robot base frame (base_link).
  tracker_world_in_base: {xyz: [0.0, 0.0, 0.0], quat_xyzw: [0.0, 0.0, 0.0, 1.0]}
  translation_scale: 1.0       # end-effector displacement per tracker displacement

paddle:
  # sensor_msgs/Joy button indices.
  buttons: {engage: 0, clutch: 1, start_episode: 2, stop_episode: 3, discard_episode: 4}
  # engage toggles teleoperation on/off; while clutch is held the arms hold and the trackers
  # can be repositioned (the offset is captured again on release).

node:
  glove_timeout_s: 0.1         # glove silence beyond this: hold the last hand command, warn
  tracker_timeout_s: 0.1       # tracker silence beyond this: hold the arm, warn
  ee_pose_max_age_s: 0.5       # the end-effector pose used to engage must be this fresh
  hold_rate_hz: 30.0           # while holding, the last commands are republished at this rate
  hands_require_engage: true   # hands follow the glove only while engaged
