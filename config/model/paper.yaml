# The paper's sizes (appendix "Training Details"): pi0.5 = PaliGemma (SigLIP So400m/14 +
# Gemma-2B) with a Gemma-300M action expert. Token split: 3 x 256 image + 2 x (196 + 1) tactile
# + 350 language + 50 action = 1562 tokens. Meant for a GPU in bf16; instantiate on the meta
# device to count parameters (python -m star_policy.model.presets paper).
name: paper
vision:
  image_size: 224
  cameras: [head_camera, left_wrist_camera, right_wrist_camera]
  encoder: {patch_size: 14, width: 1152, depth: 27, mlp_dim: 4304, num_heads: 16}   # So400m/14
tactile:
  image_size: 224
  # The paper does not give the tactile ViT's size; MAE's ViT-B/16 is our choice.
  encoder: {patch_size: 16, width: 768, depth: 12, mlp_dim: 3072, num_heads: 12}
  projector_hidden: 0            # MLP hidden width; 0 = backbone width
  force_scale_n: 25.0            # sensor saturation (config/taxels.yaml)
  vtp_checkpoint: null           # path of the VTP-pretrained tactile encoder (safetensors)
backbone: {width: 2048, depth: 18, mlp_dim: 16384, num_heads: 8, num_kv_heads: 1, head_dim: 256}  # Gemma-2B
expert: {width: 1024, depth: 18, mlp_dim: 4096, num_heads: 8, num_kv_heads: 1, head_dim: 256}     # Gemma-300M
vocab_size: 257152               # PaliGemma SentencePiece
max_token_len: 350
state_bins: 256
action_dim: 64
action_horizon: 50
# pi0.5's RoPE numbering (prompt padding and missing views take no position), what the weights
# star-convert-pi05 ports from pi0.5 were trained with (model/config.py).
token_positions: openpi
flow: {beta_alpha: 1.5, beta_beta: 1.0, time_scale: 0.999, num_steps: 10}
recipe:
  use_tactile: true
  vtp_init: true
  sparse_tactile: true
  global_tactile: true
  future_tactile: sparse
  future_tactile_weight: 1.0
  sparse_future_steps: [10, 20, 30, 40, 50]
  dense_future_steps: [1, 2, 3, 4, 5]
  mask_tactile_at_inference: false
