# Scripted expert for postcard retrieval (star_sim_bridge/expert/postcard.py): the right hand
# slides the card over the table's front edge, the left hand pinches the overhang (thumb above,
# index below) and drops it into the box. Poses in base_link (= the world at reset), metres,
# seconds, radians; hand joints in contract order (thumb_cmc_roll, thumb_cmc_yaw, thumb_mcp,
# index/ring/little abduction, index/middle/ring/little mcp).
attempts: 2                   # retries from the scene as it is after a failed attempt
slide:
  hand: right
  # Straight fingers, thumb swung over the palm (out of the table's way), pitched down so the
  # distal pads press on the card.
  posture: [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  pitch: 0.3
  yaw: 0.05                   # hand yaw about the vertical (toward +y: the right arm's reach)
  yaw_spread: 0.08
  press_point: [0.02, 0.0]    # fingers press this far behind the card's centre (+x: over the
                              # table, so the card cannot tip over the edge under them)
  press_offset: [0.008, 0.008] # ... plus or minus this, per episode
  hover: 0.04                 # fingers above the card before pressing
  depth: 0.004                # fingers commanded this far into the card ...
  target_n: 3.0               # ... and touch trims the height toward this press (N)
  gain: 0.0002                # m per N per tick
  step: 0.0003                # m per tick at most
  limit: 0.004                # m of trim at most
  goal: [0.365, -0.05]        # where the card's centre is slid to: 25 mm inside the edge,
                              # where both arms reach
  goal_spread: [0.004, 0.01]
  corrections: 2              # drags again from where the card is (it slips a little)
  lift: 0.06                  # fingers raised off the card after the slide
  park: [-0.10, -0.02, 0.0]   # then the hand waits here, relative to its start pose
grasp:
  hand: left
  open: [1.59, -0.02, 0.107, 0.0, 0.0, 0.0, 0.44, 1.5, 1.5, 1.5]     # 40 mm thumb-index gap
  closed: [1.59, -0.02, 0.318, 0.0, 0.0, 0.0, 0.672, 1.5, 1.5, 1.5]  # pads meet
  geometry_closure: 0.8       # the closure (3 mm gap) the pinch point is placed for
  approach: [-1.0, 0.03]      # from the pinch toward the wrist (horizontal; beyond 0.15 toward
                              # +y the left arm's IK gets stuck at its shoulder-roll limit)
  approach_spread: 0.07
  edge_clearance: 0.018       # pinch point in front of the table edge: the index tip under
                              # the card reaches 9 mm beyond it
  pinch_x_spread: 0.002
  pinch_y_spread: 0.01
  min_overhang: 0.02          # card beyond the pinch point for a grasp without a slide
  target_n: 2.0               # PinchGrip squeeze (N)
  target_spread: 0.3
  felt_fraction: 0.7          # closing ends when both pads feel this much of it
  close_timeout: 1.0
  # Approach: down in front of the card (at least pre from the pinch point, more where the
  # card's nearest corner needs it: the index under the card reaches index_reach ahead of its
  # pinch point plus a margin), then in at the card's height.
  pre: -0.04
  index_reach: 0.02
  via_height: 0.06
  lift: [-0.02, 0.0, 0.14]    # the hanging card (and the index) then clear the box rim
place:
  box: box
  # The card hangs from the pinch at some angle (the pads hold it along a line, so it may
  # swing about it). It is carried over the box and let go high enough that it pivots down on
  # the index and slides off it before its far end reaches the floor (resting on the floor and
  # the index, it was dragged along by the withdrawing hand); it then topples back and lies
  # about under where the pinch was.
  drop_dx: -0.03              # pinch point over the box centre plus this (x; the card reaches
                              # 12 cm beyond the pinch and must miss the back wall) ...
  drop_spread: [0.01, 0.015]  # ... plus or minus this, per episode
  clear_height: 0.04          # card's lowest point above the rim while carried
  turn: [-0.1, 0.7]           # hand yaw (rad, about the vertical, from approaching straight
                              # toward the robot) the carry may turn the card to: beyond it the
                              # left arm loses the rotation over the box
  pinch_clearance: 0.05       # pinch point above the rim when let go
  # Let go wide: thumb up, index down and back (about 60 mm between them; in the grasp's
  # 40 mm opening the card, pivoting on the index as it fell, wedged its edge against the thumb).
  release_hand: [1.59, -0.02, 0.0, 0.0, 0.0, 0.0, 0.2, 1.5, 1.5, 1.5]
  withdraw: [-0.05, 0.0, 0.0] # then the fingers are pulled back off the card's edge
  rise: 0.12                  # hand raised out of the box before going home
  settle_timeout: 2.0         # s for the card to come to rest in the box
phases: {reach: 1.5, press: 0.8, slide: 2.2, correct: 0.8, raise: 0.6, clear: 1.0, via: 1.2,
         pre: 0.8, in: 0.9, close: 0.8, lift: 1.0, carry: 2.0, aim: 0.6, lower: 1.0, release: 0.4,
         withdraw: 0.5, rise: 0.6, retreat: 1.0}
