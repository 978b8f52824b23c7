# Per-episode variation of every scripted expert's demonstrations (star_sim_bridge/expert/variation.py):
# 1 = the spreads each planner configures (timing, approach offsets, grasp points), 0 = the
# nominal plan. The draws are seeded by (scene seed, the expert node's variation_seed).
scale: 1.0
