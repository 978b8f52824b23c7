# Multi-object grasping (paper Sec. V): each hand collects two pieces of trash one after the other,
# keeping the first in the hand (different finger groups), then drops both into the trash can.
# Eight subtasks, counted independently (paper appendix: "01011111" gives a TCR of 0.75), in the
# order left grasp 1, left grasp 2, left dispose 1, left dispose 2, then the same for the right.
# File format: star_sim_bridge/tasks/spec.py.
name: multi_object_grasping
instruction: pick up the two pieces of trash on each side, one after the other, and throw them in the trash can
# Table top: centre (x, y) in base_link, half extents, height of the top surface (m).
table: {center: [0.62, 0.0], half_size: [0.28, 0.55], height: 0.72}
sequential: false

fixtures:
  - {name: trash_can, type: container, pos: [0.56, 0.0, 0.0], inner: [0.075, 0.075], height: 0.12,
     wall: 0.006, rgba: [0.3, 0.32, 0.35, 1]}

objects:
  - {name: paper_ball, mass: 0.008, pos: [0.47, 0.22, 0.022], randomize: {x: [-0.03, 0.03], y: [-0.03, 0.03]},
     geoms: [{type: sphere, size: [0.022], rgba: [0.92, 0.92, 0.88, 1]}]}
  - {name: can, mass: 0.02, pos: [0.60, 0.30, 0.05], randomize: {x: [-0.03, 0.03], y: [-0.03, 0.03], yaw: [-3.1416, 3.1416]},
     geoms: [{type: cylinder, size: [0.026, 0.05], rgba: [0.75, 0.1, 0.1, 1]}]}
  - {name: bottle_cap, mass: 0.004, pos: [0.47, -0.22, 0.008], randomize: {x: [-0.03, 0.03], y: [-0.03, 0.03]},
     geoms: [{type: cylinder, size: [0.016, 0.008], rgba: [0.1, 0.45, 0.85, 1]}]}
  - {name: snack_box, mass: 0.015, pos: [0.60, -0.30, 0.015], randomize: {x: [-0.03, 0.03], y: [-0.03, 0.03], yaw: [-3.1416, 3.1416]},
     geoms: [{type: box, size: [0.03, 0.02, 0.015], rgba: [0.95, 0.6, 0.1, 1]}]}

subtasks:
  - name: left_grasp_1
    all: [{held: {object: paper_ball, hand: left}}, {lifted: {object: paper_ball}}]
  - name: left_grasp_2
    all: [{held: {object: can, hand: left}}, {lifted: {object: can}}]
  - name: left_dispose_1
    all: [{inside: {object: paper_ball, region: trash_can}}]
  - name: left_dispose_2
    all: [{inside: {object: can, region: trash_can}}]
  - name: right_grasp_1
    all: [{held: {object: bottle_cap, hand: right}}, {lifted: {object: bottle_cap}}]
  - name: right_grasp_2
    all: [{held: {object: snack_box, hand: right}}, {lifted: {object: snack_box}}]
  - name: right_dispose_1
    all: [{inside: {object: bottle_cap, region: trash_can}}]
  - name: right_dispose_2
    all: [{inside: {object: snack_box, region: trash_can}}]
