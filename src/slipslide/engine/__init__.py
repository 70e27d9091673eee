"""The compiled engine: every numba-compiled per-sample loop of slipslide.

``fusion``: the fused train odometry (ALGORITHM.md section 8, docs/fusion.md).
"""
