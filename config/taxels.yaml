# Canonical taxel layout of one STAR hand (both hands share it; the left hand is the mirror
# image of the right, so an anatomical layout is the same for both).
#
# Canonical taxel order (the order of PointCloud2 points and of every (268,) force vector):
# regions in the order listed below, and within a region row-major, row 0 at the distal end
# (toward the fingertip; for the palm, toward the fingers) and column 0 on the thumb side.
#
# Tactile image (DESIGN.md section 5): 224x224x3 float32. Each taxel is a square block of
# cell_px x cell_px pixels at grid cell (cell_row + row, cell_col + col); cells are aligned so
# every taxel lies inside exactly one 16x16 ViT patch (2x2 taxels per patch at cell_px = 8).
#   channel 0: 1.0 where a taxel is (sensor presence; tells "no contact" from "no sensor"),
#   channel 1: 1.0 where the taxel is in contact (force > sensor.contact_threshold_n),
#   channel 2: normal force in newtons (the paper's normal-force channel).
# Non-taxel pixels are 0 in all channels.
image_size: 224
patch_size: 16
cell_px: 8

# Piezoresistive sensor model (per sensor type). The contact gate uses contact_threshold_n;
# the simulator uses the rest to make readings like the real sensor.
sensor:
  contact_threshold_n: 0.1
  dead_zone_n: 0.05
  saturation_n: 25.0
  noise_std_n: 0.01

# name: region name; link: hand link (without the side prefix) the pad is fixed to;
# rows x cols taxels; pitch_m: [row, col] spacing on the pad; cell: top-left grid cell.
regions:
  - {name: palm,           link: palm,           rows: 8, cols: 14, pitch_m: [0.0070, 0.0060], cell: [19, 6]}
  - {name: thumb_proximal, link: thumb_proximal, rows: 4, cols: 3,  pitch_m: [0.0055, 0.0050], cell: [20, 1]}
  - {name: thumb_distal,   link: thumb_distal,   rows: 4, cols: 3,  pitch_m: [0.0050, 0.0050], cell: [15, 1]}
  - {name: index_proximal, link: index_proximal, rows: 4, cols: 3,  pitch_m: [0.0060, 0.0045], cell: [14, 6]}
  - {name: index_middle,   link: index_distal,   rows: 3, cols: 3,  pitch_m: [0.0050, 0.0045], cell: [10, 6]}
  - {name: index_distal,   link: index_distal,   rows: 4, cols: 3,  pitch_m: [0.0040, 0.0045], cell: [5, 6]}
  - {name: middle_proximal, link: middle_proximal, rows: 4, cols: 3, pitch_m: [0.0060, 0.0045], cell: [14, 10]}
  - {name: middle_middle,  link: middle_distal,  rows: 3, cols: 3,  pitch_m: [0.0050, 0.0045], cell: [10, 10]}
  - {name: middle_distal,  link: middle_distal,  rows: 4, cols: 3,  pitch_m: [0.0040, 0.0045], cell: [5, 10]}
  - {name: ring_proximal,  link: ring_proximal,  rows: 4, cols: 3,  pitch_m: [0.0060, 0.0045], cell: [14, 14]}
  - {name: ring_middle,    link: ring_distal,    rows: 3, cols: 3,  pitch_m: [0.0050, 0.0045], cell: [10, 14]}
  - {name: ring_distal,    link: ring_distal,    rows: 4, cols: 3,  pitch_m: [0.0040, 0.0045], cell: [5, 14]}
  - {name: little_proximal, link: little_proximal, rows: 4, cols: 3, pitch_m: [0.0055, 0.0040], cell: [14, 18]}
  - {name: little_middle,  link: little_distal,  rows: 3, cols: 3,  pitch_m: [0.0045, 0.0040], cell: [10, 18]}
  - {name: little_distal,  link: little_distal,  rows: 4, cols: 3,  pitch_m: [0.0040, 0.0040], cell: [5, 18]}
