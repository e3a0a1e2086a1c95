"""Shared pytest fixtures and settings."""

import os

# Render through EGL unless the user chose otherwise; must precede any mujoco import.
os.environ.setdefault("MUJOCO_GL", "egl")

import flexjoint_mj  # noqa: E402,F401  (selects the GL backend before mujoco loads)
