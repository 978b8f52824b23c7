# Smallest model with every part of the paper's design; for tests (CPU, seconds).
name: tiny
vision:
  image_size: 224
  cameras: [head_camera, left_wrist_camera, right_wrist_camera]
  encoder: {patch_size: 32, width: 32, depth: 1, mlp_dim: 64, num_heads: 2}
tactile:
  image_size: 224
  encoder: {patch_size: 16, width: 32, depth: 1, mlp_dim: 64, num_heads: 2}
  projector_hidden: 0
  force_scale_n: 25.0
  vtp_checkpoint: null
backbone: {width: 32, depth: 2, mlp_dim: 64, num_heads: 2, num_kv_heads: 1, head_dim: 16}
expert: {width: 64, depth: 2, mlp_dim: 128, num_heads: 2, num_kv_heads: 1, head_dim: 16}  # wider than the 34 active action dims
vocab_size: 515                  # the built-in tokenizer
max_token_len: 128
state_bins: 256
action_dim: 64
action_horizon: 50
flow: {beta_alpha: 1.5, beta_beta: 1.0, time_scale: 0.999, num_steps: 10}
recipe:
  use_tactile: true
  vtp_init: false                # no VTP checkpoint exists for tiny
  sparse_tactile: true
  global_tactile: true
  future_tactile: sparse
  future_tactile_weight: 1.0
  sparse_future_steps: [10, 20, 30, 40, 50]
  dense_future_steps: [1, 2, 3, 4, 5]
  mask_tactile_at_inference: false
