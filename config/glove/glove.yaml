# Kinematics of the skeleton (exoskeleton) glove: one encoder per human finger joint, 21 per
# hand. Right hand; the left glove is its mirror image through the wrist's x-z plane. The URDFs
# next to this file are generated from it by `python -m star_teleop.glove.urdf` (a test checks
# they are current). A vendor's own glove URDF can replace them (config/teleop.yaml names the
# file, the wrist link and the fingertip links).
#
# Wrist frame (<side>_glove_wrist), the robot hand's convention: z from the wrist toward the
# fingers, x out of the palm (the grasping side), y toward the thumb for the right hand.
# All joints zero: a flat hand, fingers straight along z, thumb straight along its rest direction
# in the palm plane, pronated about its own axis so its pad faces the index side (a human thumb's
# nail is at right angles to the fingernails; the robot thumb's rest pose is the same). Positive
# flexion closes toward the pad (fingers toward +x, the thumb across the palm), positive abduction
# spreads a finger away from the middle finger (the middle finger's toward the thumb), positive
# thumb_cmc_abduction lifts the thumb out of the palm plane toward +x (palmar abduction), positive
# thumb_cmc_rotation pronates it further (turns the pad toward the finger pads: opposition).
# Each fingertip frame sits on the distal pad: z along the distal phalanx, x the pad normal.
# Dimensions: an adult hand (metres); limits in radians.

fingers:
  index:  {base: [0.0,  0.025, 0.094], phalanges: [0.046, 0.026, 0.020]}
  middle: {base: [0.0,  0.006, 0.097], phalanges: [0.050, 0.030, 0.022]}
  ring:   {base: [0.0, -0.012, 0.092], phalanges: [0.046, 0.028, 0.021]}
  little: {base: [0.0, -0.029, 0.084], phalanges: [0.037, 0.021, 0.019]}
  thickness: 0.016            # pad surface = half a thickness on the palm side of the bone
  pad_from_end: 0.006         # pad centre this far from the distal end
  limits:
    abduction: [-0.35, 0.45]
    mcp: [-0.35, 1.65]
    pip: [0.0, 1.9]
    dip: [-0.1, 1.4]

thumb:
  base: [0.020, 0.026, 0.042]  # CMC joint in the wrist frame
  direction_deg: 45            # rest direction, tilted from +z toward +y (thumb side)
  pronation_deg: -90           # rest rotation about the thumb's own axis: pad toward the index
  phalanges: [0.048, 0.034, 0.028]   # metacarpal, proximal, distal
  thickness: 0.018
  pad_from_end: 0.007
  limits:
    cmc_abduction: [-0.3, 1.3]   # palmar abduction: out of the palm plane, toward +x
    cmc_flexion: [-0.4, 1.0]     # across the palm toward the fingers (radial abduction < 0)
    cmc_rotation: [-0.4, 1.2]    # about the metacarpal: pronation (pad toward the finger pads)
    mcp: [-0.2, 1.3]
    ip: [-0.3, 1.5]
