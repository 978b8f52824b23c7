# Training recipe of the single-seed overfit check (bench/overfit.py): the `sim` model (without
# VTP: one scene holds nothing to pretrain on) trained on a handful of demonstrations of one
# scene until it reproduces them. A sanity check of the
# data path and the training loop, not a policy that generalizes. Format: star_policy/training/config.py.
model:
  preset: sim
  ablation: wo_vtp
  overrides: {}
  sentencepiece_model: null      # null: the built-in tokenizer (nothing to download)
data:
  batch_size: 16
  num_workers: 0                 # on 2 cores a worker process only competes with training
  normalization: quantile
  action_stats: per_step         # step 5 of a chunk spans millimetres, step 50 decimetres
  augment: false                 # the same scene every time: nothing to generalize over
optimizer:
  lr: 1.0e-3
  betas: [0.9, 0.95]
  eps: 1.0e-8
  weight_decay: 0.0              # memorizing is the point
  grad_clip_norm: 1.0
  ema_decay: 0.99
schedule:
  warmup_steps: 50
  warmup_start_factor: 0.0
  decay_steps: 0                 # 0: cosine over the whole run
  final_lr: 1.0e-5
run:
  steps: 1500
  seed: 0
  bf16: false
  log_every: 50
  save_every: 1000
  keep_last: 1
  device: cpu
  num_threads: 0
