"""leglab: an interactive lab for legged-robot locomotion learning."""

import os

# offscreen rendering (render, reports) needs no display: EGL, unless the user chose another backend.
# Set here, the package's first line, so it is in place before any of leglab's modules loads mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
