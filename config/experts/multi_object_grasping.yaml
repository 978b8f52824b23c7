# Scripted expert for multi-object grasping (star_sim_bridge/expert/multi_object.py). Poses in
# base_link (= the world at reset), metres, degrees and seconds. Settings are written for the
# left hand; the right hand mirrors them through the x-z plane of base_link.
#
# Strategy (both hands at the same time, one at a time over the trash can):
# - left, as the paper describes: pinch the paper ball (thumb + index, from above, by touch),
#   keep it there while the ring and little fingers wrap the can's top against the palm (a side
#   grasp, thumb side up; the middle finger half curled, clear of both), lift both, turn and
#   carry them over the can, open the pinch (ball), then the wrap (can).
# - right, one object at a time: pinch the bottle cap, drop it, pinch the snack box, drop it.
#   Holding both does not work with this hand as modelled: with thumb and index on the first
#   object, the second must be held by ring and little, and both right-hand objects are too
#   low for them. With the palm vertical and its edge clear of the table, the little finger
#   spans 8-24 mm above the table and the ring finger 25-42 mm: the box (30 mm tall) would meet
#   the ring finger only at its top edge and the cap (16 mm) not at all, so either would hang
#   from the little finger alone (a geometric argument from config/robot/hand.yaml; not tried
#   in the sim). The subtask order stays the paper's: grasp 1, drop 1, grasp 2, drop 2.
# - anything not in the can at the end (a slipped or failed grasp) is picked again alone.
# The task itself is unchanged. Measured (ROS-free rollout, jittered command timing 1-3
# periods, default randomization): 20/20 seeds 0-19 and 20/20 seeds 100-119 all 8 subtasks,
# 17-19 s per episode; without jitter the same.
hands:
  # together: pinch the first, keep it while wrapping the second, drop both one by one;
  # objects: picked alone one after the other (pinched).
  left: {together: [paper_ball, can]}
  right: {objects: [bottle_cap, snack_box]}
container: trash_can
attempts: 2                 # per grasp: a failed lift or drop is retried from where it lies
# Opposed thumb-index pinch family (contract joint order; middle, ring and little curled out of
# the way): pads 81 mm apart at open, touching at closed, pinch point ~(0.07, 0.028, 0.14) in
# the hand frame.
pinch:
  open: [1.59, -0.02, 0.0, 0.0, 0.0, 0.0, 0.2, 1.5, 1.5, 1.5]
  closed: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]
toward_tip: 0.006           # pinch taken this far from the pad centres toward the tips
open_margin: 0.012          # each pad this far from the object when the hand comes down
table_clearance: 0.002      # lowest fingertip above the table at the pinch
grip_n: 2.0                 # touch-regulated squeeze (weaker pad), N, varied by grip_spread
grip_spread: 0.4
axis_yaw_deg: 0.0           # pinch axis thumb -> index: along +x (thumb toward the robot)
approach_azimuth_deg: 90.0  # the wrist above and outward of the object (left: +y)
approach_elevation_deg: 80.0
approach_distance: 0.07     # pre-grasp point this far from the pinch point along the approach
objects:
  # width across the pinch (a box: per body axis x, y, z, with a preference), pinch point height
  # above the table (a fallen can: its centre), carrying height of the pinch point when picked
  # alone (the object clears the can's 0.12 m walls), offset: spread of the pinch point (m),
  # joints: pinch-family joints set otherwise for this object.
  paper_ball: {width: 0.044, pinch_height: 0.022, carry_height: 0.19, offset: 0.002, axis_spread_deg: 15,
               keep_height: 0.15,        # kept pinched at this height while the can is wrapped
               below_center: 0.022, drop_weight: 1.0,
               joints: {middle_mcp: 1.0}}   # fully curled (1.5) it would press on the can's top
  can: {width: 0.052, pinch_height: 0.080, height_spread: 0.008, carry_height: 0.24, offset: 0.002,
        axis_spread_deg: 15, cylinder: true, height: 0.10, below_center: 0.05, drop_weight: 1.0}
  bottle_cap: {width: 0.032, pinch_height: 0.011, carry_height: 0.19, offset: 0.002, axis_spread_deg: 15}
  snack_box: {widths: [0.06, 0.04, 0.03], prefer: [0.0, 0.3, -9.0], pinch_height: 0.015,
              carry_height: 0.19, offset: 0.003}
drop: [0.56, 0.03, 0.0]     # one pinched object: pinch point over the can when opening
drop_spread: 0.01           # (z: the object's carrying height); spread of every drop point
away: [0.45, 0.25, 0.0]     # where the hand leaves to after a drop (z: as the drop)
# Side wrap of the can by its top (left hand; the right would mirror it): palm normal in
# base_link, turned by yaw_deg about the vertical, thumb side up, fingers pitched down; where the
# centre of the can's top sits in the hand frame (x out of the palm, y toward the thumb as for
# the right hand, z along the fingers). Level fingers and a palm facing the robot's midline put
# far cans (x > 0.61 m) out of the arm's reach: the hand stalled 10-20 mm short and tipped the
# can when the fingers closed.
wrap:
  palm_normal: [0.0, -1.0, 0.0]
  yaw_deg: 40
  yaw_spread_deg: 10
  pitch_deg: 32
  point: [0.04, -0.002, 0.038]   # can against the palm; its top just below the middle finger
  point_spread: 0.004
  height_spread: 0.004
  approach_distance: 0.06     # pre-grasp: this far out from the palm ...
  above: 0.02                 # ... and this far above
  open: [0.0, 0.0]            # ring, little mcp
  closed: [1.3, 1.3]          # beyond contact: the servos squeeze
  lift: 0.04                  # lifted this far (straight up higher is out of the arm's reach)
  rise_fraction: 0.4          # both objects reach their carrying height this far to the drop
# Dropping two carried objects: their middle (weighted by drop_weight) over the can's centre,
# the hand turned about the vertical so that they lie drop_heading_deg from the wrist (the other
# way round the can is out of reach), the lowest object's bottom (below_center under its
# centre) rim_clearance over the walls; an object counts as carried while its centre is
# carried_above the table.
rim_clearance: 0.03
drop_heading_deg: -82       # left: -90 = toward -y (the midline)
carried_above: 0.06
# Phase durations (s), varied per episode; each phase moves on a minimum-jerk profile and holds.
phases: {reach: 1.5, approach: 0.6, descend: 0.8, settle: 0.2, close: 0.6, lift: 1.0, carry: 1.4,
         release: 0.5, leave: 0.8, wrap_reach: 1.8, wrap_approach: 1.0, wrap_close: 0.8, raise: 1.0}
