"""The VTLA model (ROS-free): encoders, Gemma-style backbone + action expert, attention mask,
flow matching, future tactile heads, tokenizer, presets and checkpoints."""
