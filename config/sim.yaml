# MuJoCo simulation of the STAR robot (`ros2 run star_sim_bridge sim`). Node parameters with
# the same names (task, seed, realtime, render_width, render_height) override these defaults.

task: earbud_flipping     # a file name in config/tasks/ without .yaml
seed: 0
realtime: true            # false: run as fast as the CPU allows (nodes follow /clock)
# Lockstep (star-eval's default): the sim waits for the policy node's permits on
# /star/lockstep/permit, so physics never outruns the policy and a trial's outcome does not
# depend on the CPU (star_sim_bridge/lockstep.py). timeout_s without a permit: warn, run free.
lockstep:
  enabled: false
  timeout_s: 30.0

physics:
  timestep: 0.002         # s (500 Hz); every publish rate below is kept exactly in sim time
  settle_time: 0.3        # s of physics after a reset, before the episode starts (not on /clock)
  # Contact softness of every geom (MuJoCo solref/solimp). MuJoCo's default (0.02 s) lets
  # light objects sink millimetres into the skin when squeezed; 2 timesteps keeps a 6 g earbud
  # pinched at 3 N within 0.3 mm and its taxel forces summing to the squeeze.
  contact_solref: [0.004, 1.0]
  contact_solimp: [0.95, 0.99, 0.001, 0.5, 2.0]

# Publish rates in sim time (Hz). Contract rates by default (star_msgs_py.contract.TOPICS).
rates:
  joint_states: 100.0
  ee_pose: 30.0
  tactile: 30.0
  cameras: 30.0           # images and camera_info, the same stamp
  clock: 250.0            # /clock granularity seen by use_sim_time nodes
  episode_status: 10.0    # also published at once whenever a subtask completes
  task_detection: 30.0    # how often the subtask detectors look at the scene

# Tracking disturbances for demonstrations (star_sim_bridge/disturbance.py; star-collect
# --disturb): in seeded windows each arm and hand is sent a little off its commanded target
# (a half-sine bump), never while its hand touches something; the recorded commands stay the
# expert's own, leading back from the disturbed state. Off for everything else.
disturbance:
  enabled: false
  rate_hz: 0.6              # windows per second per side
  duration_s: [0.3, 0.8]
  ee_m: 0.01                # peak EE position offset (m)
  ee_rad: 0.05              # peak EE rotation (rad)
  hand_rad: 0.08            # peak offset per hand joint (rad)
  seed: 0                   # with the episode seed: the windows' draws

# Offscreen rendering (MUJOCO_GL=egl; on CPU machines that is Mesa's software renderer).
# width/height null: each camera's native resolution (contract.CAMERAS: head 1280x800, wrists
# 640x528). Otherwise every camera renders its full field of view at width x height and its
# CameraInfo is scaled to match (pixels need not stay square).
render:
  width: 224
  height: 224
  shadows: false
  msaa_samples: 0
  reflections: false
  skybox: false

# Piezoresistive taxel model on top of MuJoCo's touch sensors; noise, dead zone and saturation
# come from config/taxels.yaml (sensor:). noise: false gives the ideal sensor.
tactile:
  noise: true

# Arm inverse kinematics for ee_command (damped least squares on pinocchio Jacobians, joint
# limits enforced). A target it cannot reach is approached as closely as the arm allows, with
# a warning; the arm then moves toward the solution at no more than max_joint_speed.
ik:
  max_iterations: 60
  position_tolerance: 0.0005     # m
  orientation_tolerance: 0.005   # rad
  damping: 0.02
  orientation_weight: 0.3        # m per rad: trades position against orientation error
  posture_gain: 0.05             # pull of the redundant DoF toward the home posture
  max_step: 0.2                  # rad per iteration
  max_joint_speed: 2.5           # rad/s, arm joint targets slew at most this fast
