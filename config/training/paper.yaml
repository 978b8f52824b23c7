# The paper's post-training recipe (appendix "Training Details": batch 256, pi0.5 architecture)
# with openpi's pi0.5 optimizer defaults (AdamW b1 0.9, b2 0.95, eps 1e-8, weight decay 1e-10,
# clip 1.0; cosine from 2.5e-5 after 1k warmup steps to 2.5e-6 at 30k). Needs a GPU, the VTP
# tactile encoder (`star-train --stage vtp --config vtp_paper --output runs/vtp_paper`, or
# --vtp-checkpoint) and PaliGemma's tokenizer file. Format: star_policy/training/config.py.
model:
  preset: paper
  ablation: null
  overrides:
    tactile: {vtp_checkpoint: runs/vtp_paper/tactile_encoder.safetensors}
  sentencepiece_model: null      # path to paligemma_tokenizer.model
data:
  batch_size: 256
  num_workers: 8
  normalization: quantile
  augment: true                  # openpi camera augmentation (training/augment.py), seeded per step
optimizer:
  lr: 2.5e-5
  betas: [0.9, 0.95]
  eps: 1.0e-8
  weight_decay: 1.0e-10
  grad_clip_norm: 1.0
  ema_decay: 0.99                # weight EMA saved in checkpoints, used for inference (openpi)
schedule:
  warmup_steps: 1000
  warmup_start_factor: 0.0
  decay_steps: 30000
  final_lr: 2.5e-6
run:
  steps: 30000
  seed: 0
  bf16: true
  log_every: 100
  save_every: 1000
  keep_last: 3
  device: cuda
  parallel: fsdp                 # under torchrun: FSDP2 shards the 3.5 B model (training/distributed.py)
  num_threads: 0
