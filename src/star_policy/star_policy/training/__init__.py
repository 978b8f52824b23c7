"""Training the VTLA model on exported STAR datasets (ROS-free): the chunk dataset, the recipe
(AdamW, warmup + cosine, gradient clipping, optional bf16 autocast), resumable checkpoints and
the ``star-train`` command."""
