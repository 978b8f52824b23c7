# Earbud flipping (paper Sec. V): flip an earbud by 180 degrees with the thumb and index finger.
# Subtasks (sequential): grasp, rotate via in-hand manipulation, release. The earbud is smaller
# than the fingertips and hidden by them in both wrist views, so the in-hand phase leans on touch.
# File format: star_sim_bridge/tasks/spec.py.
name: earbud_flipping
instruction: flip the earbud over with the thumb and index finger
# Table top: centre (x, y) in base_link, half extents, height of the top surface (m).
# A rubber mat on it (MuJoCo contact softness of the top: 0.5 N at 1 mm, 1 N at 1.5 mm, 2 N at
# 2.2 mm): the roll then forgives a pinch height error of a millimetre or two (docs/sim.md).
table: {center: [0.62, 0.0], half_size: [0.28, 0.55], height: 0.72,
        mat: {solref: [0.01, 1.0], solimp: [0.9, 0.95, 0.003, 0.5, 2]}}
sequential: true

objects:
  # A real earbud's size and shape (an AirPods Pro 2 bud is 31 x 22 x 24 mm, 5.3 g): a 29 x 25 x 23 mm
  # rounded body (an ellipsoid) and a nozzle. An earlier 12 mm tall body sat below what the
  # fingertip pads reach (with the finger ends on the table the pad centres are 11 mm up, so a
  # pinch closed above it). The nozzle is drawn but does not collide (it would sit under a
  # fingertip at some yaws). The body takes the pads' torsional friction (condim 4, their skin's
  # coefficient: a fingertip's contact patch): pinched at one taxel per pad it would otherwise
  # hang from the pinch axis like a pendulum, turning to wherever its centre of mass lies below
  # an off-centre pinch (measured: 66 deg in the air after a pinch a few mm off its centre).
  - name: earbud
    mass: 0.0055
    pos: [0.50, -0.24, 0.0117]     # on the table top (z above the top), lying flat
    # Lying across the table (long axis along y), within +-15 deg of it. Not the full circle: at
    # the 64 px views the policies learn from, the earbud is 2-4 px wide and its two axes differ
    # by a fraction of a pixel, so no policy can see which way it lies, and the pinch the expert
    # takes along its long axis (the wrist's yaw follows it) cannot be learnt: trained on 40
    # scenes of the full circle, a policy's first chunk missed the wrist's orientation by 5-114
    # deg (docs/results.md). The expert rolls it with the pinch up to 25 deg off the long axis.
    quat: [0.70711, 0.0, 0.0, 0.70711]
    damping: 0.00002               # rolling resistance: set down, it rocks to rest in ~0.2 s
    randomize: {x: [-0.04, 0.04], y: [-0.04, 0.04], yaw: [-0.2618, 0.2618]}
    geoms:
      - {type: ellipsoid, size: [0.0145, 0.0125, 0.0115], rgba: [0.95, 0.95, 0.95, 1],
         condim: 4, friction: [1.0, 0.0005, 0.0001]}
      - {type: capsule, fromto: [0.013, 0, -0.004, 0.022, 0, -0.004], size: [0.0035],
         rgba: [0.85, 0.85, 0.85, 1], visual: true}
      - {type: cylinder, size: [0.0065, 0.0004], pos: [0, 0, 0.0112], rgba: [0.1, 0.3, 0.8, 1],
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
