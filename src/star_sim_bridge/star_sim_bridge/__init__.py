"""MuJoCo model of the STAR robot and its tasks, and a node that publishes the real robot's topics and obeys its commands."""
import os

# The sim renders offscreen; EGL (GPU or Mesa's software renderer) unless the user chose a
# backend. MuJoCo reads this when it first creates a GL context.
os.environ.setdefault("MUJOCO_GL", "egl")
