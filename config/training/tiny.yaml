# Training recipe for the `tiny` model preset: runs on a 2-core CPU in minutes (tests, `make demo`).
# Trained from scratch, so a higher peak learning rate and a short warmup than the paper's
# post-training from a pi0.5 checkpoint. Format: star_policy/training/config.py.
model:
  preset: tiny
  ablation: null
  overrides:
    max_token_len: 224           # the prompt of the longest task instruction (98 characters) is 187 tokens
  sentencepiece_model: null      # null: the built-in tokenizer (nothing to download)
data:
  batch_size: 8
  num_workers: 0                 # on 2 cores a worker process only competes with training
  normalization: quantile
  augment: true                  # openpi camera augmentation (training/augment.py), seeded per step
optimizer:
  lr: 1.0e-3
  betas: [0.9, 0.95]
  eps: 1.0e-8
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
  ema_decay: 0.99                # weight EMA saved in checkpoints, used for inference (openpi)
schedule:
  warmup_steps: 50
  warmup_start_factor: 0.0
  decay_steps: 0                 # 0: cosine over the whole run
  final_lr: 1.0e-5
run:
  steps: 600
  seed: 0
  bf16: false                    # measured slower than fp32 for this size on the 2-core CPU
  log_every: 20
  save_every: 200
  keep_last: 2
  device: cpu
  num_threads: 0
