# CPU-deployable default: every part of the paper's design, sized so one 50-step chunk (prefix +
# 10 cached Euler steps, full contact) took ~70 ms on 2 shared cores (goal <= 150 ms; bench/model.py).
name: cpu
vision:
  image_size: 224
  cameras: [head_camera, left_wrist_camera, right_wrist_camera]
  encoder: {patch_size: 28, width: 192, depth: 3, mlp_dim: 768, num_heads: 3}   # 64 tokens per view
tactile:
  image_size: 224
  encoder: {patch_size: 16, width: 128, depth: 2, mlp_dim: 512, num_heads: 4}
  projector_hidden: 0
  force_scale_n: 25.0
  vtp_checkpoint: null
backbone: {width: 256, depth: 4, mlp_dim: 768, num_heads: 4, num_kv_heads: 1, head_dim: 32}
expert: {width: 128, depth: 4, mlp_dim: 384, num_heads: 4, num_kv_heads: 1, head_dim: 32}
vocab_size: 515                  # the built-in tokenizer
max_token_len: 160              # BOS + "Task: ..., State: <64 bins>;\nAction: " fits a ~70-character instruction
state_bins: 256
action_dim: 64
action_horizon: 50
flow: {beta_alpha: 1.5, beta_beta: 1.0, time_scale: 0.999, num_steps: 10}
recipe:
  use_tactile: true
  vtp_init: true                 # training needs tactile.vtp_checkpoint (or the wo_vtp ablation)
  sparse_tactile: true
  global_tactile: true
  future_tactile: sparse
  future_tactile_weight: 1.0
  sparse_future_steps: [10, 20, 30, 40, 50]
  dense_future_steps: [1, 2, 3, 4, 5]
  mask_tactile_at_inference: false
