# Scripted expert for multi-object grasping (star_sim_bridge/expert/multi_object.py). Poses in
# base_link (= the world at reset), metres, degrees and seconds. Settings are written for the
# left hand; the right hand mirrors them through the x-z plane of base_link.
hands:                      # each hand's objects, in the order it picks them (task file order)
  left: [paper_ball, can]
  right: [bottle_cap, snack_box]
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
  paper_ball: {width: 0.044, pinch_height: 0.022, carry_height: 0.19, offset: 0.002, axis_spread_deg: 15}
  can: {width: 0.052, pinch_height: 0.080, height_spread: 0.008, carry_height: 0.24, offset: 0.002, axis_spread_deg: 15}
  bottle_cap: {width: 0.032, pinch_height: 0.011, carry_height: 0.19, offset: 0.002, axis_spread_deg: 15}
  snack_box: {widths: [0.06, 0.04, 0.03], prefer: [0.0, 0.3, -9.0], pinch_height: 0.015, carry_height: 0.19, offset: 0.003}
drop: [0.56, 0.03, 0.0]     # pinch point over the can when opening (z: the carrying height)
drop_spread: 0.01
away: [0.45, 0.25, 0.0]     # where the hand leaves to after a drop (z: the carrying height)
# Phase durations (s); each phase moves on a minimum-jerk profile and then holds.
phases: {reach: 1.5, approach: 0.6, descend: 0.8, settle: 0.2, close: 0.6, lift: 1.0, carry: 1.4, release: 0.5, leave: 0.8}
