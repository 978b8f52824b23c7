"""The policy node's ROS-free core: the newest complete observation, action chunking (openpi-style
replanning, optional ACT temporal ensembling), safety (stale streams, bad chunks, per-tick step
limits) and the inference worker thread. ``star_policy.infer_node`` is the thin ROS shell."""
