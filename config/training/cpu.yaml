# Training recipe for the `cpu` model preset (the CPU-deployable policy): the whole STAR recipe,
# the tactile encoder starting from VTP (tactile.vtp_checkpoint, made first by
# `star-train --stage vtp --config vtp_cpu --output runs/vtp_cpu`; the path is relative to the
# directory star-train runs in, `--vtp-checkpoint` gives another). `ablation: wo_vtp` trains
# the paper's "w/o VTP" instead. Format: star_policy/training/config.py.
model:
  preset: cpu
  ablation: null
  overrides:
    max_token_len: 224           # the prompt of the longest task instruction (98 characters) is 187 tokens
    tactile: {vtp_checkpoint: runs/vtp_cpu/tactile_encoder.safetensors}
  sentencepiece_model: null
data:
  batch_size: 32
  num_workers: 2
  normalization: quantile
  augment: true                  # openpi camera augmentation (training/augment.py), seeded per step
optimizer:
  lr: 3.0e-4
  betas: [0.9, 0.95]
  eps: 1.0e-8
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
  ema_decay: 0.99                # weight EMA saved in checkpoints, used for inference (openpi)
schedule:
  warmup_steps: 500
  warmup_start_factor: 0.0
  decay_steps: 0
  final_lr: 3.0e-6
run:
  steps: 20000
  seed: 0
  bf16: true
  log_every: 50
  save_every: 2000
  keep_last: 3
  device: cpu
  num_threads: 0
