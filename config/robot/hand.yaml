# Dimensions, joint limits, couplings and masses of the STAR 10-actuated-DoF tactile hand
# (16 joints: 10 actuated + 6 passive). Right hand; the left hand is its mirror image through
# the hand's x-z plane. The MJCF files in this folder are generated from this file and
# taxels.yaml by `star-generate-description` (tests check they are current).
#
# Hand frame (<side>_hand_base, at the wrist flange): z from the wrist toward the fingers,
# x out of the palm (the grasping side), y toward the thumb for the right hand (-y for the left).
# Joint angles: positive flexion closes the hand, positive abduction spreads a finger away from
# the middle finger, positive thumb_cmc_roll turns the thumb about the palm's long axis from beside
# the palm to in front of it (opposition), positive thumb_cmc_yaw swings it toward the index.

palm:
  size: [0.025, 0.084, 0.090]     # thickness (x), width (y), length (z) in metres
  mass: 0.45

fingers:
  # base: MCP position in the hand frame [x, y, z]; lengths of the proximal and distal links;
  # width/thickness of the phalanges.
  index:  {base: [0.0,  0.028, 0.092], proximal: 0.046, distal: 0.046, width: 0.017, thickness: 0.016}
  middle: {base: [0.0,  0.009, 0.094], proximal: 0.050, distal: 0.048, width: 0.017, thickness: 0.016}
  ring:   {base: [0.0, -0.010, 0.092], proximal: 0.046, distal: 0.046, width: 0.017, thickness: 0.016}
  little: {base: [0.0, -0.028, 0.086], proximal: 0.040, distal: 0.040, width: 0.015, thickness: 0.014}
  phalanx_mass: 0.035

thumb:
  # Base, direction and lengths tuned for teleoperation (fitted to the bench/retarget.py glove
  # motions before the pronation below). With it, and the motions' thumb re-posed to match within
  # human ranges: retargeted fingertip error 5.0 mm mean, a human pinch -> a 1.8 mm robot pinch.
  base: [0.0137, 0.031, 0.040]     # CMC position in the hand frame (on the palm, thumb side)
  direction_deg: 52                # rest direction, tilted from +z toward +y (thumb side)
  # Pronation of the thumb about its own long axis: in opposition (thumb_cmc_roll ~1.5) the
  # thumb pad then faces the index and middle pads (an opposed pinch, pad normals within
  # 13-31 deg of the pinch line for 4-30 mm objects) instead of meeting them at a slant.
  pronation_deg: -90
  metacarpal: 0.046
  proximal: 0.0415
  distal: 0.030
  width: 0.019
  thickness: 0.017
  mass: 0.040

# Actuated joints: range [lo, hi] in rad. Order and names are the contract's
# (star_msgs_py.contract.HAND_ACTUATED_JOINTS).
actuated:
  thumb_cmc_roll:   [0.0, 1.6]
  thumb_cmc_yaw:    [-0.3, 1.0]
  thumb_mcp:        [0.0, 1.2]
  index_abduction:  [-0.25, 0.35]
  ring_abduction:   [-0.25, 0.35]
  little_abduction: [-0.25, 0.40]
  index_mcp:        [0.0, 1.6]
  middle_mcp:       [0.0, 1.6]
  ring_mcp:         [0.0, 1.6]
  little_mcp:       [0.0, 1.6]

# Passive joints: q_passive = ratio * q_driver (MuJoCo joint equality, polycoef [0, ratio]).
passive:
  thumb_ip:          {driver: thumb_mcp,  ratio: 1.1}
  index_pip:         {driver: index_mcp,  ratio: 1.1}
  middle_pip:        {driver: middle_mcp, ratio: 1.1}
  ring_pip:          {driver: ring_mcp,   ratio: 1.1}
  little_pip:        {driver: little_mcp, ratio: 1.1}
  little_metacarpal: {driver: little_mcp, ratio: 0.25}   # palm cupping with the little finger

actuator:
  kp: 6.0            # position servo gain (N m / rad)
  damping: 0.08      # joint damping (N m s / rad)
  force_limit: 3.0   # N m

pad_thickness: 0.002   # tactile pad on the grasping face of each link
taxel_protrusion: 0.0006   # each taxel is a sphere whose cap stands this far above the pad surface
# Friction of the taxels' skin: sliding, torsional (m: resisting torque per newton about the contact
# normal, a soft fingertip's contact patch), rolling. MuJoCo applies the torsional part only to
# contacts with objects that ask for it (condim 4, e.g. the earbud): held at one taxel per pad, an
# earbud would otherwise turn freely about the pinch axis under gravity, as no fingertip lets it.
skin_friction: [1.2, 0.001, 0.001]
