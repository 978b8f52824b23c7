# Scripted expert for multi-object grasping (star_sim_bridge/expert/multi_object.py). Poses in
# base_link (= the world at reset), metres and seconds.
# Per hand: which object to pick and where to drop it; a hand not listed holds its start pose.
# Only the left hand's can is scripted: subtasks left_grasp_2 and left_dispose_2, i.e. TCR 2/8
# = 0.25 at best and never a success (8/8). Measured with direct sim stepping and commands
# every 34, 68 or 100 ms at random (the timing the nodes give on a loaded CPU): 20 of 20 seeds.
# Earlier settings (grasp 1 cm lower, 1.5/1.2 s reach/approach) worked with regular commands
# but stalled 12-22 mm short of far cans (x > 0.61 m) under jittered ones: the IK's solution
# branch depends on the command history near the arm's reach limit. The same grasp mirrored
# to the right hand missed the low snack box and bottle cap, so the right hand holds.
hands:
  left:
    object: can
    grasp_height: 0.045         # grasp point above the object's centre (the can is 0.1 m tall)
    drop: [0.56, 0.0, 0.97]     # grasp point over the trash can's opening
# Side grasp (left hand; the right hand mirrors it through the x-z plane): palm normal and
# finger direction in base_link, fingers pitched 20 degrees down.
palm_normal: [0.0, -1.0, 0.0]
finger_direction: [0.940, 0.0, -0.342]
grasp_point: [0.04, 0.0, 0.06]  # where the object sits, in the hand frame (x out of the palm)
approach_offset: [0.0, 0.07, 0.03]   # pre-grasp point relative to the grasp point (left hand)
lift: 0.12
open_hand: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
closed_hand: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.2, 1.2, 1.2, 1.2]   # contract joint order
# Phase durations (s); each phase moves on a minimum-jerk profile and then holds.
phases: {reach: 2.0, approach: 2.0, settle: 0.4, close: 1.0, lift: 1.2, carry: 1.5, release: 0.8,
         retreat: 1.2}
