# Scripted expert for earbud flipping (star_sim_bridge/expert/earbud.py). Metres, seconds, degrees;
# poses in base_link. Hand joints in the contract order (thumb_cmc_roll, thumb_cmc_yaw, thumb_mcp,
# index/ring/little abduction, index/middle/ring/little mcp).
hand: right
object: earbud
# Opposed thumb-index pinch: wide open (58 mm between the pads' tips) to closed; the unused
# fingers curled out of the way.
open_hand: [1.59, -0.02, 0.023, 0.0, 0.0, 0.0, 0.348, 1.5, 1.5, 1.5]
closed_hand: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]
toward_tip: 0.006            # the pinch is taken this far from the pad centres toward the tips
grip_n: 2.0                  # squeeze until the weaker pad reads this force (touch)
approach_yaw_deg: 197        # horizontal direction from the earbud to the wrist
approach_elevation_deg: 80   # of the pinch -> wrist direction above the table
table_clearance_m: 0.002     # fingers at least this far above the table top
lift_m: 0.03
press_m: 0.003               # set down this much lower, so the table turns the earbud
roll_speed_m_s: 0.02
roll_max_m: 0.07
rolled_deg: 170              # roll until the earbud's top has turned this far, or as far as it goes
flipped_deg: 160             # turned over: done (and no lift-and-turn needed)
carry_grip_n: 3.0            # else lift it, turn the hand by what is left, put it down
turn_height_m: 0.04
turn_margin_deg: 5
drop_m: 0.003                # release with the earbud's face this far above the table
t_turn: 1.5
retreat_m: 0.06
attempts: 3
t_reach: 2.0
t_descend: 1.2
t_close: 0.8
t_lift: 1.0
t_release: 0.6
t_retreat: 1.0
vary:                        # per-episode variation (config/experts/variation.yaml scale)
  approach_yaw_deg: 10
  approach_elevation_deg: 4
  pinch_offset_m: 0.002
