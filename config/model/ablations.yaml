# Named overlays for the rows of the paper's Tab. II (training recipe) and Tab. III (tactile).
# Use: load_config("cpu", ablation="wo_sttr"); each overlay is merged into the preset.
wo_star:        # Tab. II "Ours w/o STAR": all tactile tokens, no VTP, no global token, no SFTP
  recipe: {vtp_init: false, sparse_tactile: false, global_tactile: false, future_tactile: none}
wo_vtp:         # Tab. II "w/o VTP": tactile encoder starts random
  recipe: {vtp_init: false}
wo_sttr:        # Tab. II "w/o STTR": inactive tactile patch tokens stay attendable
  recipe: {sparse_tactile: false}
wo_gttr:        # Tab. II "w/o GTTR": no per-hand global tactile token
  recipe: {global_tactile: false}
wo_sftp:        # Tab. II "w/o SFTP": no future tactile prediction
  recipe: {future_tactile: none}
dftp:           # Tab. II "w/o SFTP, w/ DFTP": predict steps 1..5 instead of 10..50
  recipe: {future_tactile: dense}
wo_tactile:     # Tab. III "w/o T": no tactile input
  recipe: {use_tactile: false, future_tactile: none}
mask_tactile:   # Tab. III "mask T": tactile tokens masked at inference only
  recipe: {mask_tactile_at_inference: true}
