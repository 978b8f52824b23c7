# Stacked-book retrieval (paper Sec. V): the target book stands tightly packed in a row, so the
# index finger hooks its top edge to tip it out, then thumb and middle finger grasp it. The
# hooking contact lies behind the book's top edge, out of the cameras' view.
# Subtasks (sequential): pull out, grasp, safely retrieve from the stack, place down.
# File format: star_sim_bridge/tasks/spec.py.
name: stacked_book_retrieval
instruction: pull out the red book and put it down on the table
# Table top: centre (x, y) in base_link, half extents, height of the top surface (m).
table: {center: [0.62, 0.0], half_size: [0.28, 0.55], height: 0.72}
sequential: true

fixtures:
  - {name: bookend_left, type: box, pos: [0.64, 0.078, 0.09], size: [0.075, 0.005, 0.09]}
  - {name: bookend_right, type: box, pos: [0.64, -0.078, 0.09], size: [0.075, 0.005, 0.09]}
  - {name: shelf_back, type: box, pos: [0.721, 0.0, 0.09], size: [0.005, 0.083, 0.09]}

regions:
  shelf: {center: [0.64, 0.0, 0.105], half_size: [0.08, 0.085, 0.12]}

# The five books take the five slots in a random order (permute), each pushed in a little.
permute: [target_book, book_1, book_2, book_3, book_4]
objects:
  - {name: target_book, mass: 0.30, pos: [0.64, -0.058, 0.1051], randomize: {x: [-0.004, 0.004]},
     geoms: [{type: box, size: [0.075, 0.014, 0.105], rgba: [0.8, 0.15, 0.12, 1]}]}
  - {name: book_1, mass: 0.30, pos: [0.64, -0.029, 0.1051], randomize: {x: [-0.004, 0.004]},
     geoms: [{type: box, size: [0.075, 0.014, 0.105], rgba: [0.15, 0.35, 0.7, 1]}]}
  - {name: book_2, mass: 0.30, pos: [0.64, 0.0, 0.1051], randomize: {x: [-0.004, 0.004]},
     geoms: [{type: box, size: [0.075, 0.014, 0.105], rgba: [0.2, 0.55, 0.3, 1]}]}
  - {name: book_3, mass: 0.30, pos: [0.64, 0.029, 0.1051], randomize: {x: [-0.004, 0.004]},
     geoms: [{type: box, size: [0.075, 0.014, 0.105], rgba: [0.85, 0.7, 0.2, 1]}]}
  - {name: book_4, mass: 0.30, pos: [0.64, 0.058, 0.1051], randomize: {x: [-0.004, 0.004]},
     geoms: [{type: box, size: [0.075, 0.014, 0.105], rgba: [0.5, 0.3, 0.6, 1]}]}

subtasks:
  - name: pull
    any:
      - {displaced: {object: target_book, min_m: 0.02}}
      - {tilted: {object: target_book, min_deg: 12}}
  - name: grasp
    all:
      - {held: {object: target_book, thumb: true}}
  - name: retrieve
    all:
      - {held: {object: target_book}}
      - {outside: {object: target_book, region: shelf}}
      - {upright: {objects: [book_1, book_2, book_3, book_4], max_deg: 20}}
  - name: place
    all:
      - {resting: {object: target_book}}
      - {outside: {object: target_book, region: shelf}}
      - {upright: {objects: [book_1, book_2, book_3, book_4], max_deg: 20}}
