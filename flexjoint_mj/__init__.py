"""flexjoint_mj: an electrically driven two-link flexible-joint robot in MuJoCo,
controlled through its motor voltages by type-1 and interval type-2 fuzzy
controllers tuned by particle swarm optimisation."""

from flexjoint_mj import _gl

# Must run before anything imports mujoco (MuJoCo reads MUJOCO_GL on import).
_gl.select_backend()

__version__ = "0.1.0"
