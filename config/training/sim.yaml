# Training recipe of the `sim` model preset (bench/learn.py): the whole STAR recipe on scripted
# demonstrations, sized for a 2-core CPU. The tactile encoder starts from VTP
# (`star-train --stage vtp --config vtp_sim`); `ablation: wo_vtp` trains without it.
# Format: star_policy/training/config.py.
model:
  preset: sim
  ablation: null
  overrides:
    tactile: {vtp_checkpoint: runs/vtp_sim/tactile_encoder.safetensors}
  sentencepiece_model: null
data:
  batch_size: 16
  num_workers: 0                 # on 2 cores a worker process only competes with training
  normalization: quantile
  action_stats: per_step         # step 5 of a chunk spans millimetres, step 50 decimetres
  augment: false
optimizer:
  lr: 1.0e-3
  betas: [0.9, 0.95]
  eps: 1.0e-8
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
  ema_decay: 0.99
schedule:
  warmup_steps: 100
  warmup_start_factor: 0.0
  decay_steps: 0
  final_lr: 1.0e-5
run:
  steps: 3000
  seed: 0
  bf16: false
  log_every: 50
  save_every: 1000
  keep_last: 1
  device: cpu
  num_threads: 0
