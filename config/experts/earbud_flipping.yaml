# Scripted expert for earbud flipping (star_sim_bridge/expert/earbud.py). Metres, seconds, degrees;
# poses in base_link. Hand joints in the contract order (thumb_cmc_roll, thumb_cmc_yaw, thumb_mcp,
# index/ring/little abduction, index/middle/ring/little mcp).
hand: right
object: earbud
# Opposed thumb-index pinch: wide open (58 mm between the pads' tips) to closed; the unused
# fingers curled out of the way.
open_hand: [1.59, -0.02, 0.023, 0.0, 0.0, 0.0, 0.348, 1.5, 1.5, 1.5]
closed_hand: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]
geometry_closure: 0.45       # where the pads touch the 29 mm long earbud (for the hand's rotation)
toward_tip: 0.006            # the pinch is taken this far from the pad centres toward the tips
grip_n: 2.0                  # squeeze until the weaker pad reads this force (touch) to lift it;
roll_grip_n: 1.0             # this while rolling: the friction about the axle grows with it
                             # (~2 mN m per N from the contacts' spread, measured, and 2 x 1 mm
                             # torsional), below ~0.6 N a pad lost contact when
                             # the observations came 1-2 ticks late
# The pinch axis lies along the earbud's long axis (its round ends between the pads, the nearly
# round 25 x 23 mm cross-section to roll on); the wrist on the side of it nearest this yaw
# (horizontal direction from the earbud to the wrist):
approach_yaw_deg: 197
# The right arm reaches the pinch (and a 40 mm roll either way, anywhere in the earbud's +-4 cm)
# with the thumb -> index axis along -cross(up, wrist) for wrist yaws up to 200 deg and along
# +cross(up, wrist) from 220 deg (IK within 0.5 mm); between, neither: the pinch axis turns off
# the earbud's long axis (by up to 10 deg) to the nearer end of this gap.
reach_gap_yaw_deg: [200, 220]
approach_elevation_deg: 80   # of the pinch -> wrist direction above the table
# The pads meet at ~13 deg, so they touch the earbud's ends ~2 mm below its centre and the
# fingertips reach ~9 mm below the contacts. Pinched 2 mm above its centre, the contacts sit at
# the pads' distal taxel rows and the fingertips start ~4 mm above the table (at the centre:
# 1.5 mm, used up within a second as the earbud slides up between the pads).
pinch_dz_m: 0.002
table_clearance_m: 0.0005    # the pinch never lower than this above the fingertips' table contact
lift_m: 0.015
# The lift carries the earbud this far along the pinch axis (thumb -> index), so it is set down
# beside where it lay: set down where it was picked, the scene, touch and the hand's pose looked
# as they did before the lift, and a policy (which sees only the present) could not tell "lift
# now" from "roll now" (measured: trained so, it lifted and set down again and again).
carry_m: 0.012
# Roll: the pinch moves along the table perpendicular to the axle, the earbud's lowest point kept
# press_m into the table's rubber mat (ground truth; config/tasks/earbud_flipping.yaml: ~1 N at
# 1.5 mm). Pressed this deep, a pinch height error still rolls it (6 seeds each, a constant EE
# height bias added to the expert's commands: +-1 mm 6/6, +2 mm 4/6, -2 mm 5/6; on the rigid
# table +1 mm was 2/6). Too deep, the load along the pads slides the earbud up between them
# toward the palm, using up the fingertips' room.
press_m: 0.0015
roll_speed_m_s: 0.015
roll_max_m: 0.07
height_gain: 0.5             # per tick, of the way to the servoed pinch height
stall_window_s: 0.3          # the roll stalls when the earbud turned slower than this fraction of
stall_fraction: 0.3          # a wheel rolling at the hand's speed over this window: press deeper
press_rate_m_s: 0.002        # (and ease off at the same rate once it rolls again)
press_max_m: 0.0015
lean_deg: 5                  # roll the way the earbud leans when it leans more than this,
roll_default: 1              # else along +cross(axis, up) (1) or against it (-1)
rolled_deg: 170              # roll until the earbud's top has turned this far, or to this margin
rolled_margin_deg: 4         # of the most a turn about the axle can tip it (top off its plane)
overroll_m: 0.003            # then roll on this far (~14 deg): the earbud stays upside down (150 deg
                             # and more) from a roll ~44 deg short of the planned one to ~16 past it
flipped_deg: 160             # turned over: done (no further attempt)
retreat_m: 0.06
attempts: 3
t_reach: 2.0
t_descend: 1.2
# The lift starts on the tick the weaker pad first reads half the grip force (the grip goes on
# squeezing to it during the lift's slow start): a fixed wait after the touch held the hand
# still for 13-19 ticks (0.4-0.6 s) that looked all alike, so a policy could not tell when to lift.
t_close: 0.0
t_lift: 0.8
t_set_down: 0.5
t_release: 0.6
t_retreat: 1.0
vary:                        # per-episode variation (config/experts/variation.yaml scale; seeds
  axis_yaw_deg: 10           # 100-119 direct: 20/20 at 1x these, 19/20 at 1.5x, 18/20 at 2x,
  approach_elevation_deg: 6  # 17/20 at 2.5x). Pinch axis off the earbud's long axis.
  pinch_offset_m: 0.0015     # along the axle and across it
  grip_n: 0.5
  roll_grip_n: 0.25
  lift_m: 0.005
  carry_m: 0.003
  press_m: 0.0005
  roll_speed_m_s: 0.004
