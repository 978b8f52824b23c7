# Scripted expert for multi-object grasping (star_sim_bridge/expert/multi_object.py). Poses in
# base_link (= the world at reset), metres, degrees and seconds. Settings are written for the
# left hand; the right hand mirrors them through the x-z plane of base_link.
hands:
  # together: pinch the first, keep it while wrapping the second, drop both one by one;
  # objects: picked alone one after the other (pinched). Either way, an object left out of the
  # can at the end is picked again alone.
  left: {together: [paper_ball, can]}
  right: {objects: [bottle_cap, snack_box]}
container: trash_can
attempts: 2                 # per object: a failed lift or drop is retried from where it lies
# Opposed thumb-index pinch family (contract joint order; middle, ring and little curled out of
# the way): pads 81 mm apart at open, touching at closed, pinch point ~(0.07, 0.028, 0.14).
pinch:
  open: [1.59, -0.02, 0.0, 0.0, 0.0, 0.0, 0.2, 1.5, 1.5, 1.5]
  closed: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]
toward_tip: 0.006           # pinch taken this far from the pad centres toward the tips
open_margin: 0.012          # each pad this far from the object when the hand comes down
table_clearance: 0.002      # lowest finger above the table at the pinch
grip_n: 2.0                 # touch-regulated squeeze (weaker pad), N
axis_yaw_deg: 0.0           # pinch axis thumb -> index: along +x (thumb toward the robot)
approach_azimuth_deg: 90.0  # the wrist above and outward of the object (left: +y)
approach_elevation_deg: 80.0
approach_distance: 0.07     # pre-grasp point this far from the pinch point along the approach
objects:
  # width across the pinch (a box: per body axis x, y, z), pinch point height above the table,
  # carrying height of the pinch point (the object must clear the can's 0.12 m walls)
  paper_ball: {width: 0.044, pinch_height: 0.022, carry_height: 0.19, keep_height: 0.15, offset: 0.002, axis_spread_deg: 15,
               below_center: 0.022, drop_weight: 1.0, joints: {middle_mcp: 1.0}}
  can: {width: 0.052, pinch_height: 0.080, height_spread: 0.008, carry_height: 0.24, offset: 0.002, axis_spread_deg: 15,
        cylinder: true, height: 0.10, below_center: 0.05, drop_weight: 1.0}
  bottle_cap: {width: 0.032, pinch_height: 0.011, carry_height: 0.19, offset: 0.002, axis_spread_deg: 15}
  snack_box: {widths: [0.06, 0.04, 0.03], prefer: [0.0, 0.3, -9.0], pinch_height: 0.015, carry_height: 0.19, offset: 0.003}
drop: [0.56, 0.03, 0.0]     # pinch point over the can when opening (z: the carrying height)
drop_spread: 0.01
away: [0.45, 0.25, 0.0]     # where the hand leaves to after a drop (z: the carrying height)
# Side wrap of the can by its top (left hand; the right mirrors it): palm normal in base_link,
# thumb side up, fingers horizontal; where the centre of the can's top sits in the hand frame
# (x out of the palm, y toward the thumb as for the right hand, z along the fingers).
wrap:
  palm_normal: [0.0, -1.0, 0.0]
  yaw_deg: 40                 # palm normal turned forward (fingers outward): reach
  yaw_spread_deg: 10
  pitch_deg: 32               # fingers pitched down: reach
  point: [0.04, -0.002, 0.038]
  point_spread: 0.004
  height_spread: 0.004
  approach_distance: 0.06    # pre-grasp: this far out from the palm, and above by
  above: 0.02
  open: [0.0, 0.0]            # ring, little mcp
  closed: [1.3, 1.3]
  lift: 0.04                  # lifted this far off the table (higher is out of reach)
  rise_fraction: 0.4          # both objects reach their carrying height this far to the drop
# Dropping two carried objects: their middle (weighted by drop_weight) over the can's centre,
# the lowest object's bottom (below_center under its centre) rim_clearance over the walls; an
# object counts as carried while its centre is carried_above the table.
rim_clearance: 0.03
drop_heading_deg: -82       # the objects lie this way from the wrist (left: -90 = toward -y)
carried_above: 0.06
# Phase durations (s); each phase moves on a minimum-jerk profile and then holds.
phases: {reach: 1.5, approach: 0.6, descend: 0.8, settle: 0.2, close: 0.6, lift: 1.0, carry: 1.4, release: 0.5, leave: 0.8,
         wrap_reach: 1.8, raise: 1.0, wrap_approach: 1.0, wrap_close: 0.8}
