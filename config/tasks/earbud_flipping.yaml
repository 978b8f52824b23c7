# Earbud flipping (paper Sec. V): flip an earbud by 180 degrees with the thumb and index finger.
# Subtasks (sequential): grasp, rotate via in-hand manipulation, release. The earbud is smaller
# than the fingertips and hidden by them in both wrist views, so the in-hand phase leans on touch.
# File format: star_sim_bridge/tasks/spec.py.
name: earbud_flipping
instruction: flip the earbud over with the thumb and index finger
# Table top: centre (x, y) in base_link, half extents, height of the top surface (m).
table: {center: [0.62, 0.0], half_size: [0.28, 0.55], height: 0.72}
sequential: true

objects:
  - name: earbud
    mass: 0.006
    pos: [0.50, -0.24, 0.0062]     # on the table top (z above the top), lying flat
    randomize: {x: [-0.04, 0.04], y: [-0.04, 0.04], yaw: [-3.1416, 3.1416]}
    geoms:
      - {type: ellipsoid, size: [0.011, 0.009, 0.006], rgba: [0.95, 0.95, 0.95, 1]}
      - {type: capsule, fromto: [0.006, 0, -0.0022, 0.028, 0, -0.0022], size: [0.0035],
         rgba: [0.95, 0.95, 0.95, 1]}
      - {type: cylinder, size: [0.0055, 0.0004], pos: [0, 0, 0.0058], rgba: [0.1, 0.3, 0.8, 1],
         visual: true}            # the blue speaker mesh marks the face that starts up

subtasks:
  - name: grasp
    all:
      - {held: {object: earbud, thumb: true}}
      - {lifted: {object: earbud}}
  - name: rotate
    all:
      - {held: {object: earbud}}
      - {rotated: {object: earbud, axis: [0, 0, 1], min_deg: 150}}
  - name: release
    all:
      - {resting: {object: earbud}}
      - {rotated: {object: earbud, axis: [0, 0, 1], min_deg: 150}}
