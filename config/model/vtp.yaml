# Visual-tactile joint pretraining (VTP) sizes per policy preset (star_policy/model/vtp.py).
# Both modality encoders take the preset's tactile.encoder, so the pretrained tactile ViT loads
# into that preset's policy (tactile.vtp_checkpoint). mask_ratio: the paper's 75 % per modality.
tiny:
  {fusion_depth: 1, decoder_width: 32, decoder_depth: 1, decoder_mlp_dim: 64, decoder_heads: 2, mask_ratio: 0.75}
sim:
  {fusion_depth: 1, decoder_width: 32, decoder_depth: 1, decoder_mlp_dim: 64, decoder_heads: 2, mask_ratio: 0.75}
cpu:
  {fusion_depth: 1, decoder_width: 128, decoder_depth: 2, decoder_mlp_dim: 512, decoder_heads: 4, mask_ratio: 0.75}
paper:   # fusion depth is our choice (the paper gives none); decoder: MAE's 8 x 512
  {fusion_depth: 4, decoder_width: 512, decoder_depth: 8, decoder_mlp_dim: 2048, decoder_heads: 16, mask_ratio: 0.75}
