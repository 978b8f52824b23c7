# Sized to learn the simulated tasks from scripted demonstrations on a 2-core CPU in minutes
# (bench/learn.py), keeping every part of the paper's design: sparse-global tactile tokens, the
# future tactile heads, the flow-matching action expert with cached-prefix Euler sampling. What
# is smaller than `cpu`: 64 px views (what the sim renders for learning) through a convolutional
# stem (a ViT from scratch needs far more images than a few dozen demonstrations hold), a narrow
# tactile encoder, a 3-layer backbone and expert.
name: sim
vision:
  image_size: 64
  cameras: [head_camera, left_wrist_camera, right_wrist_camera]
  encoder: {patch_size: 16, width: 96, depth: 1, mlp_dim: 192, num_heads: 3, stem: conv}   # 16 tokens per view
tactile:
  image_size: 224
  encoder: {patch_size: 16, width: 32, depth: 1, mlp_dim: 64, num_heads: 2}
  projector_hidden: 0
  force_scale_n: 25.0
  vtp_checkpoint: null
backbone: {width: 128, depth: 3, mlp_dim: 256, num_heads: 4, num_kv_heads: 1, head_dim: 32}
expert: {width: 128, depth: 3, mlp_dim: 256, num_heads: 4, num_kv_heads: 1, head_dim: 32}
vocab_size: 515                  # the built-in tokenizer
max_token_len: 224               # the prompt of the longest task instruction (98 characters) is 187 tokens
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
