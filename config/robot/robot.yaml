# The STAR wheeled bimanual robot (paper appendix "Robot System Setup"): wheeled base, 2-DoF
# legs, 3-DoF waist, 3-DoF head, two 7-DoF arms ending in the tactile hands of hand.yaml, a
# head camera and two wrist cameras. `star-generate-description` turns this file into
# star_robot.xml (tests check it is current); MuJoCo and pinocchio both read that file.
#
# Frames: base_link sits on the floor under the base centre, x forward, y left, z up. At zero
# joint angles the legs and torso stand straight up and the arms hang down, palms facing the
# body. The left arm is the mirror image of the right through the x-z plane (same angle,
# mirrored motion). Lengths in metres, masses in kg, angles in rad; every link is a capsule
# (from `from` to `to`, radius `radius`) or a box (`size` = half extents) carrying its mass,
# and MuJoCo computes each link's inertia from it (written out explicitly for pinocchio).
#
# Joint servos: kp (N m/rad), kv (N m s/rad, the servo's damping), armature (reflected rotor
# inertia, kg m^2), force limit (N m). Legs, waist and head hold their home angles; the arms
# follow ee_command through IK; the hands follow joint_command.

base:
  mass: 45.0
  chassis: {size: [0.30, 0.25, 0.11], pos: [0.0, 0.0, 0.19]}
  wheel_radius: 0.08
  wheels: [[0.20, 0.22], [0.20, -0.22], [-0.20, 0.22], [-0.20, -0.22]]
  # Holonomic (mecanum) base driven by cmd_vel in base_link: velocity servos on the planar
  # joints base_x, base_y, base_yaw. A cmd_vel older than cmd_vel_timeout stops the base.
  max_linear_velocity: 0.8     # m/s
  max_angular_velocity: 1.2    # rad/s
  linear_gain: 3000.0          # N per m/s
  angular_gain: 800.0          # N m per rad/s
  cmd_vel_timeout: 0.5         # s

# Torso chain from the base top to the torso: legs (2), waist (3).
torso_chain:
  - {joint: leg_ankle_pitch, pos: [0.0, 0.0, 0.30], axis: [0, 1, 0], range: [-0.3, 1.2],
     kp: 4000, kv: 300, armature: 0.5, force: 600,
     link: {mass: 6.0, capsule: {from: [0, 0, 0], to: [0, 0, 0.32], radius: 0.07}}}
  - {joint: leg_knee_pitch, pos: [0.0, 0.0, 0.32], axis: [0, 1, 0], range: [-2.2, 0.1],
     kp: 4000, kv: 300, armature: 0.5, force: 600,
     link: {mass: 6.0, capsule: {from: [0, 0, 0], to: [0, 0, 0.32], radius: 0.065}}}
  - {joint: waist_pitch, pos: [0.0, 0.0, 0.32], axis: [0, 1, 0], range: [-0.4, 1.6],
     kp: 3000, kv: 200, armature: 0.4, force: 400,
     link: {mass: 1.0, capsule: {from: [0, 0, 0], to: [0, 0, 0.02], radius: 0.06}}}
  - {joint: waist_roll, pos: [0.0, 0.0, 0.02], axis: [1, 0, 0], range: [-0.4, 0.4],
     kp: 3000, kv: 200, armature: 0.4, force: 400,
     link: {mass: 1.0, capsule: {from: [0, 0, 0], to: [0, 0, 0.02], radius: 0.06}}}
  - {joint: waist_yaw, pos: [0.0, 0.0, 0.02], axis: [0, 0, 1], range: [-1.5, 1.5],
     kp: 3000, kv: 200, armature: 0.4, force: 400,
     link: {name: torso, mass: 14.0, box: {size: [0.11, 0.17, 0.21], pos: [0.0, 0.0, 0.23]}}}

# Head chain from the torso (neck) to the head link.
head_chain:
  - {joint: head_yaw, pos: [0.0, 0.0, 0.46], axis: [0, 0, 1], range: [-1.5, 1.5],
     kp: 80, kv: 4, armature: 0.02, force: 20,
     link: {mass: 0.4, capsule: {from: [0, 0, 0], to: [0, 0, 0.05], radius: 0.03}}}
  - {joint: head_pitch, pos: [0.0, 0.0, 0.05], axis: [0, 1, 0], range: [-0.6, 1.3],
     kp: 80, kv: 4, armature: 0.02, force: 20,
     link: {mass: 0.2, capsule: {from: [0, 0, 0], to: [0, 0, 0.01], radius: 0.03}}}
  - {joint: head_roll, pos: [0.0, 0.0, 0.01], axis: [1, 0, 0], range: [-0.5, 0.5],
     kp: 80, kv: 4, armature: 0.02, force: 20,
     link: {name: head, mass: 1.6, box: {size: [0.08, 0.09, 0.09], pos: [0.02, 0.0, 0.08]}}}

# Right arm from its shoulder on the torso to the wrist flange (the left arm is mirrored).
# Positive shoulder/elbow pitch swings backward; positive shoulder roll swings toward the body.
shoulder: [0.0, -0.21, 0.40]   # right shoulder in the torso frame
arm_chain:
  - {joint: shoulder_pitch, pos: [0.0, 0.0, 0.0], axis: [0, 1, 0], range: [-3.1, 1.0],
     kp: 900, kv: 40, armature: 0.15, force: 120,
     link: {mass: 0.6, capsule: {from: [0, 0, 0], to: [0, -0.02, 0], radius: 0.045}}}
  - {joint: shoulder_roll, pos: [0.0, -0.03, 0.0], axis: [1, 0, 0], range: [-1.9, 0.4],
     kp: 900, kv: 40, armature: 0.15, force: 120,
     link: {mass: 0.6, capsule: {from: [0, 0, 0], to: [0, 0, -0.04], radius: 0.045}}}
  - {joint: shoulder_yaw, pos: [0.0, 0.0, -0.04], axis: [0, 0, 1], range: [-2.6, 2.6],
     kp: 600, kv: 25, armature: 0.1, force: 80,
     link: {mass: 1.8, capsule: {from: [0, 0, 0], to: [0, 0, -0.26], radius: 0.042}}}
  - {joint: elbow_pitch, pos: [0.0, 0.0, -0.26], axis: [0, 1, 0], range: [-2.5, 0.05],
     kp: 600, kv: 25, armature: 0.1, force: 80,
     link: {mass: 1.3, capsule: {from: [0, 0, 0], to: [0, 0, -0.22], radius: 0.038}}}
  - {joint: wrist_yaw, pos: [0.0, 0.0, -0.22], axis: [0, 0, 1], range: [-2.8, 2.8],
     kp: 200, kv: 6, armature: 0.04, force: 30,
     link: {mass: 0.4, capsule: {from: [0, 0, 0], to: [0, 0, -0.03], radius: 0.033}}}
  - {joint: wrist_pitch, pos: [0.0, 0.0, -0.03], axis: [0, 1, 0], range: [-1.3, 1.3],
     kp: 200, kv: 6, armature: 0.04, force: 30,
     link: {mass: 0.2, capsule: {from: [0, 0, 0], to: [0, 0, -0.01], radius: 0.03}}}
# The wrist roll joint turns the hand base itself: the hand is the arm's last link. (Pinocchio
# 4.1 misplaces sites of a jointless body below another jointless body, and the palm is one.)
# Its axis is given in the wrist-pitch link; hand_mount places the hand base in that link:
# hand z along the forearm (down at zero angles), palm normal (hand x) toward the body, thumb
# (hand y) forward.
wrist_roll: {joint: wrist_roll, axis: [1, 0, 0], range: [-1.0, 1.0],
             kp: 200, kv: 6, armature: 0.04, force: 30}
hand_mount: {pos: [0.0, 0.0, -0.05], xaxis: [0, 1, 0], zaxis: [0, 0, -1]}

# Home posture: crouched legs, torso leaning 0.3 rad forward, head looking at the table,
# forearms forward with the palms down. Arm angles are the right arm's; the left mirrors them.
home:
  leg_ankle_pitch: 0.6
  leg_knee_pitch: -1.2
  waist_pitch: 0.9
  head_pitch: 0.75
  shoulder_pitch: -0.5
  shoulder_roll: -0.15
  elbow_pitch: -1.3
  wrist_yaw: 1.5708

# Cameras (contract.CAMERAS sets their names and native resolutions): pinhole intrinsics at the
# native resolution (principal point at the image centre) and the mount in the parent link,
# given by the optical axis (where the camera looks) and the image "up" direction.
cameras:
  head_camera:
    parent: head
    pos: [0.10, 0.0, 0.08]
    look: [1.0, 0.0, 0.0]
    up: [0.0, 0.0, 1.0]
    focal_px: 700.0           # 85 deg horizontal, 60 deg vertical field of view
  wrist_camera:               # right wrist; the left is mirrored. In the hand base frame:
    pos: [-0.06, 0.06, -0.04] # on a bracket 6 cm above the back of the wrist and 6 cm to its
    look: [0.9, -0.25, 1.0]   # side, looking past the hand's edge toward the fingertips: what
    up: [-1.0, 0.0, 0.0]      # lies ahead of and beside the hand stays in view while it
                              # reaches and closes (over the knuckles, the palm hid it); contact
                              # on the palm side stays hidden
    focal_px: 330.0           # 88 deg horizontal, 77 deg vertical field of view
