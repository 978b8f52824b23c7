# Postcard retrieval (paper Sec. V): a postcard lies flat on the table, too thin to pick up; slide
# it over the table edge, grasp the overhanging part, and place it into the box.
# Subtasks (sequential): slide to the edge, grasp, place into the box.
# File format: star_sim_bridge/tasks/spec.py.
name: postcard_retrieval
instruction: slide the postcard to the table edge, pick it up and put it in the box
# Table top: centre (x, y) in base_link, half extents, height of the top surface (m).
table: {center: [0.62, 0.0], half_size: [0.28, 0.55], height: 0.72}
sequential: true

fixtures:
  - {name: box, type: container, pos: [0.55, 0.28, 0.0], inner: [0.105, 0.085], height: 0.06,
     wall: 0.005, rgba: [0.6, 0.45, 0.25, 1]}

objects:
  - name: postcard
    mass: 0.01
    pos: [0.53, -0.12, 0.0016]
    randomize: {x: [-0.03, 0.03], y: [-0.05, 0.05], yaw: [-0.5, 0.5]}
    # Friction 0.5 (paper on wood; was MuJoCo's default 1.0): MuJoCo takes the larger of two
    # geoms' coefficients, so the card slid on the table at 1.0 and the fingers (1.0 at the
    # fingertips, 1.2 at the taxels) could not drag it without slipping most of the way; now the
    # card meets the table at 0.8 (the table's) and the fingers at 1.0-1.2.
    geoms:
      - {type: box, size: [0.075, 0.05, 0.0015], rgba: [0.95, 0.9, 0.75, 1],
         friction: [0.5, 0.005, 0.0001]}

subtasks:
  - name: slide
    all:
      - {overhang: {object: postcard, min_m: 0.02}}
  - name: grasp
    all:
      - {held: {object: postcard, thumb: true}}
      - {lifted: {object: postcard}}
  - name: place
    all:
      - {inside: {object: postcard, region: box}}
      - {released: {object: postcard}}
