# The paper's VTP run (appendix "Training Details": MAE after M2VTP, batch 1024, 15,000 steps,
# about one epoch of the frames with touch) for the `paper` policy's tactile encoder (sizes
# config/model/vtp.yaml[paper]). Optimizer: MAE's AdamW (betas 0.9/0.95, weight decay 0.05,
# base lr 1.5e-4 per 256 samples -> 6e-4 at batch 1024), warmup 5 % of the steps as MAE's
# 40 of 800 epochs; the paper gives none of these. Needs a GPU.
# Format: star_policy/training/config.py (vtp_trainer.py lists the keys VTP ignores).
model:
  preset: paper
  overrides: {}
data:
  batch_size: 1024
  num_workers: 8
optimizer:
  lr: 6.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.05
  grad_clip_norm: 1.0
schedule:
  warmup_steps: 750
  decay_steps: 0
  final_lr: 0.0
run:
  steps: 15000
  seed: 0
  bf16: true
  log_every: 100
  save_every: 1000
  keep_last: 3
  device: cuda
