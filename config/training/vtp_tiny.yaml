# VTP pretraining (star-train --stage vtp) of the `tiny` policy's tactile encoder: for tests.
# Sizes: config/model/vtp.yaml[tiny]. Format: star_policy/training/config.py (vtp_trainer.py
# says which keys VTP ignores).
model:
  preset: tiny
  overrides: {}
data:
  batch_size: 8
  num_workers: 0
optimizer:
  lr: 1.0e-3
  betas: [0.9, 0.95]
  weight_decay: 0.05
  grad_clip_norm: 1.0
schedule:
  warmup_steps: 20
  decay_steps: 0
  final_lr: 1.0e-5
run:
  steps: 200
  seed: 0
  bf16: false
  log_every: 10
  save_every: 100
  keep_last: 2
  device: cpu
