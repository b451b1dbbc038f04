"""leglab: an interactive lab for legged-robot locomotion learning."""

import os

# offscreen rendering (render, reports) needs no display: EGL, unless the user chose another backend.
# Set here, the package's first line, so it is in place before any of leglab's modules loads mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

# torch's OpenMP threads spin for a while after every op by default, on the same two cores as MuJoCo's batch
# threads: a PPO rollout then stepped physics ~15 % slower than MuJoCo alone (collection 0.95 → 0.80 s per
# 12,288 steps, measured). Passive waiting hands the cores back at once. libgomp reads it when torch loads,
# so it must be set before leglab's modules import torch; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
