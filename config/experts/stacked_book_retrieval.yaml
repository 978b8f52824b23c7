# draft
side: auto
hands:
  #      roll  yaw  t_mcp i_abd r_abd l_abd i_mcp m_mcp r_mcp l_mcp
  open:   [1.6, -0.2, 0.0, 0.0, 0.0, 0.0, 0.6, 0.40, 1.5, 1.5]
  closed: [1.6, -0.2, 0.2, 0.0, 0.0, 0.0, 0.6, 0.72, 1.5, 1.5]
press: 0.008
press_spread: 0.0
grasp_point: [0.0, 0.018]
grasp_spread: [0.0, 0.0]
hook_turn_deg: -60
hook_turn_spread_deg: 0
tilt_deg: 30
tilt_spread_deg: 0
above: 0.06
above_spread: 0.0
grip_n: 5.0
grip_spread_n: 0.0
index_off_mcp: 1.5
extract: 0.18
extract_up: 0.03
place: [0.455, 0.12]
place_spread: [0.0, 0.0]
place_above: 0.015
set_deg: 3
clearance: 0.08
retreat_up: 0.08
phases: {raise: 1.0, reach: 2.0, hook: 1.0, pull: 2.5, grasp: 1.0, curl: 0.8, extract: 2.0,
         carry: 2.0, lower: 0.8, set: 1.5, release: 0.6, retreat: 1.0, return: 1.5, home: 1.5}
