# VTP pretraining (star-train --stage vtp) of the `cpu` policy's tactile encoder (DESIGN
# section 6; sizes config/model/vtp.yaml[cpu]). The paper trains ~1 epoch of its 200 h at
# batch 1024 (15k steps); a few sim demonstrations hold a few hundred pairs with touch, so this
# recipe runs many epochs of them. AdamW with MAE's betas and weight decay (0.9/0.95, 0.05);
# the learning rate and length are our choice for this CPU. Writes
# runs/vtp_cpu/tactile_encoder.safetensors when run as the README says, the file the `cpu`
# policy recipe loads. Format: star_policy/training/config.py (vtp_trainer.py lists the keys
# VTP ignores).
model:
  preset: cpu
  overrides: {}
data:
  batch_size: 32
  num_workers: 2
optimizer:
  lr: 5.0e-4
  betas: [0.9, 0.95]
  weight_decay: 0.05
  grad_clip_norm: 1.0
schedule:
  warmup_steps: 100
  decay_steps: 0
  final_lr: 1.0e-5
run:
  steps: 600
  seed: 0
  bf16: false
  log_every: 20
  save_every: 200
  keep_last: 2
  device: cpu
