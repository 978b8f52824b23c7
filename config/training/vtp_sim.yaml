# VTP pretraining (star-train --stage vtp) of the `sim` policy's tactile encoder (sizes
# config/model/vtp.yaml[sim]), run by bench/learn.py on its demonstrations before the policy:
# a few hundred steps over the (wrist image, tactile image) pairs with touch. Writes
# <output>/tactile_encoder.safetensors, which learn.py hands to the policy recipe with
# --vtp-checkpoint. Format: star_policy/training/config.py (vtp_trainer.py lists the keys VTP ignores).
model:
  preset: sim
  overrides: {}
data:
  batch_size: 16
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
  steps: 300
  seed: 0
  bf16: false
  log_every: 20
  save_every: 300
  keep_last: 1
  device: cpu
