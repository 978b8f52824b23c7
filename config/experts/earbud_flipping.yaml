# Scripted expert for earbud flipping (star_sim_bridge/expert/earbud.py). Metres, seconds, degrees;
# poses in base_link. Hand joints in the contract order (thumb_cmc_roll, thumb_cmc_yaw, thumb_mcp,
# index/ring/little abduction, index/middle/ring/little mcp).
hand: right
object: earbud
# Opposed thumb-index pinch: wide open (58 mm between the pads' tips) to closed; the unused
# fingers curled out of the way.
open_hand: [1.59, -0.02, 0.023, 0.0, 0.0, 0.0, 0.348, 1.5, 1.5, 1.5]
closed_hand: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]
geometry_closure: 0.45       # the closure at which the pads touch the 29 mm long earbud (hand rotation)
toward_tip: 0.006            # the pinch is taken this far from the pad centres toward the tips
grip_n: 2.0                  # squeeze until the weaker pad reads this force (touch) to lift
roll_grip_n: 1.0             # and this while rolling (lighter: less friction about the axle)
# The pinch axis lies along the earbud's long axis; the wrist on the side of it nearest this yaw
# (horizontal direction from the earbud to the wrist):
approach_yaw_deg: 197
# The right arm reaches the pinch (and a 40 mm roll either way, anywhere in the earbud's +-4 cm)
# with the thumb -> index axis along -cross(up, wrist) for wrist yaws up to 200 deg and along
# +cross(up, wrist) from 220 deg (IK within 0.5 mm); between, neither: the pinch axis turns off
# the earbud's long axis (by up to 10 deg) to the nearer end of this gap.
reach_gap_yaw_deg: [200, 220]
approach_elevation_deg: 80   # of the pinch -> wrist direction above the table
pinch_dz_m: 0.002            # pinch this far above the earbud's centre: the pads touch it near their tips
table_clearance_m: 0.0005    # fingertips at least this far above the table top
lift_m: 0.015
press_m: 0.0003              # the earbud's lowest point this far into the table while rolling
roll_speed_m_s: 0.015        # the pinch moves along the table at this speed
roll_max_m: 0.07
height_gain: 0.5             # per tick, of the way to the servoed pinch height
stall_window_s: 0.3          # the roll stalls when the earbud turned slower than this fraction of
stall_fraction: 0.3          # a wheel rolling at the hand's speed over this window: press deeper
press_rate_m_s: 0.002        # (and ease off at the same rate once it rolls again)
press_max_m: 0.0015
lean_deg: 5                  # roll the way the earbud leans when it leans more than this,
roll_default: 1              # else along +cross(axis, up) (1) or against it (-1)
rolled_deg: 170              # roll until the earbud's top has turned this far, or to this margin
rolled_margin_deg: 4         # of the most a turn about the axle can tip it (its top off the axle's plane)
flipped_deg: 160             # turned over: done
retreat_m: 0.06
attempts: 3
t_reach: 2.0
t_descend: 1.2
t_close: 0.8
t_lift: 0.8
t_set_down: 0.5
t_release: 0.6
t_retreat: 1.0
vary:                        # per-episode variation (config/experts/variation.yaml scale)
  axis_yaw_deg: 6            # pinch axis off the earbud's long axis
  approach_elevation_deg: 4
  pinch_offset_m: 0.001      # along the axle and across it
  grip_n: 0.3
  roll_grip_n: 0.15
  press_m: 0.0001
  roll_speed_m_s: 0.003
