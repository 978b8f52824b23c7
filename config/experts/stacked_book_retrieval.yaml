# Scripted expert for stacked-book retrieval (star_sim_bridge/expert/books.py): the index
# fingertip presses on the target's top and tips it out of the row along its arc, the thumb and
# middle finger pinch its exposed top by touch, the hand draws it out along its long axis and
# stands it on the table beside the row. Lengths in metres (book frame: x back, z up), angles in
# degrees, times in seconds. Each `*_spread` is the per-episode variation (uniform, +-) that
# variation.yaml's `scale` multiplies; the spreads below all still succeed (see the README).
#
# The task file is unchanged: its books (0.15 x 0.028 x 0.21 m, 0.3 kg, 1 mm apart) are within
# this hand's reach and strength. The index needs ~10-15 N on the top (0.6-1.1 N m at its MCP,
# force limit 3 N m) to drag the top toward the robot; the pinch holds the 2.9 N book with 5 N
# per pad (friction 1.2).
side: auto            # auto: the left hand for books at y >= 0, the right for the others
attempts: 3           # retries while the book is still in the row (fell back off the finger)
hands:
  #          roll  yaw  t_mcp i_abd r_abd l_abd i_mcp m_mcp r_mcp l_mcp   (index_mcp: searched)
  # Hook and pull: thumb swung toward the index and middle extended, both above the
  # neighbours' tops (>= 13 mm clearance along the whole pull).
  pull:   [1.6, 1.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.2, 1.5, 1.5]
  # Pinch across the book: opposed thumb and middle open (57 mm), the ring and little curled.
  open:   [1.6, -0.2, 0.0, 0.0, 0.0, 0.0, 0.6, 0.40, 1.5, 1.5]
  closed: [1.6, -0.2, 0.2, 0.0, 0.0, 0.0, 0.6, 0.72, 1.5, 1.5]
# Index contact pressed this far into the book's top: the friction that drags it (the arc of a
# point on the top rises as the book tips, so a light touch rides up and off it while the book
# stays). Measured over seeds 0-7 with command jitter: 8 and 12 mm tip and retrieve 8 of 8,
# 6 mm 5 of 8, 3 mm none.
press: 0.0095
press_spread: 0.001
# Pinch point on the book: x from its centre (toward the spine < 0), depth below its top. Near
# the centre the book hangs nearly upright in the pinch; 2 cm toward the spine it hangs 13 deg
# back. Further back, the thumb touched the neighbours' front-top edges.
grasp_point: [-0.01, 0.018]
grasp_spread: [0.004, 0.003]
hook_turn_deg: -30    # the hand turned about the pinch axis at the hook, relative to the grasp
hook_turn_spread_deg: 8
tilt_deg: 31          # tipped this far before the grasp (it balances on its edge at 35.5)
tilt_spread_deg: 2
tilt_slack_deg: 8     # the pull fails (and the attempt ends) if the book lags more than this
above: 0.06           # the reach ends this far above the hook
above_spread: 0.015
approach_spread: [0.01, 0.01, 0.01]
# Before the thumb swings down beside the book the hand moves this far to the thumb's side (the
# thumb's pad is 7 mm off the face when open; the arm tracks within 4-8 mm under the index's
# load): swinging it in centred, it hit the book's edge at up to 150 N.
aside: 0.006
grip_n: 5.0           # pinch force by touch (weaker pad); at 3 N the book slipped out while swinging
grip_spread_n: 0.8
index_off_mcp: 1.5    # the index curls off the book's top before the draw
extract: 0.18         # draw along the book's long axis
extract_up: 0.03
lifted: 0.09          # the draw fails unless the book rose this far
place: [0.455, 0.12]  # the book's centre on the table: x, and y beside its slot on the hand's side
place_spread: [0.015, 0.02]
place_above: 0.015    # carried to this far above the table, then lowered onto its bottom edge
set_deg: 1            # stood up to this lean before letting go
clearance: 0.08       # hand raised this far above its home pose on the way there and back
retreat_up: 0.08
timeout: 1.0          # how long a phase waits for its condition
duration_spread: 0.15 # every phase's duration +- 15 %
phases: {raise: 1.0, reach: 2.0, hook: 1.0, pull: 2.5, preshape: 0.6, grasp: 1.0, curl: 0.8,
         extract: 2.0, carry: 2.0, lower: 0.8, set: 1.5, release: 0.6, retreat: 1.0, return: 1.5,
         home: 1.5}
