"""The two plants: MuJoCo with a motor-electrics layer, and the analytic reference.

Both take terminal voltages, saturate them to ``±voltage_limit`` and hold them over
one control period (1 ms by default), integrated by the adaptive IMEX scheme of
:mod:`flexjoint_mj.integration` (or fixed 0.5 ms RK4 steps on request), and both
report the 10-state ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]`` of
:mod:`flexjoint_mj.dynamics`.

The subpackage has one job per module, and every public name is importable from
here:

* :mod:`~flexjoint_mj.plant.plants`: :class:`AnalyticPlant` and :class:`MujocoPlant`,
  with the measured comparison of MuJoCo's integration schemes (:data:`INTEGRATORS`,
  :data:`ELECTRICS`).
* :mod:`~flexjoint_mj.plant.mjcf`: the MJCF model as an ``mujoco.MjSpec`` with every
  number from the parameters (:func:`build_spec`), where its files are
  (:data:`ROBOT_XML`, :data:`SCENE_XML`), and the joint layout
  (:data:`JOINT_STATE_INDEX`, :func:`qpos_from_state`, :data:`ROTOR_MOUNTS`).
* :mod:`~flexjoint_mj.plant.stage_kernels`: the numba-compiled integrators (adaptive
  and RK4) that call MuJoCo's C functions through their addresses, for the plant and
  for MuJoCo-backed batches of closed loops.
* :mod:`~flexjoint_mj.plant.engine`: compiled models and their data, one ``mjData``
  per worker thread and one ``mjModel`` per distinct plant, and the kernels' handles.
"""

from flexjoint_mj import _gl

# MuJoCo loads its GL backend on import; the package defers that choice to the first
# frame it renders, so that a missing or invalid MUJOCO_GL fails only what renders.
# Every module that imports mujoco lives here or imports this package first.
_gl.import_mujoco()

from flexjoint_mj.plant.mjcf import (  # noqa: E402 (after MuJoCo's import above)
    ELECTRICS,
    JOINT_STATE_INDEX,
    MODELS_DIR,
    ROBOT_XML,
    ROTOR_MOUNTS,
    SCENE_XML,
    build_spec,
    qpos_from_state,
)
from flexjoint_mj.plant.plants import INTEGRATORS, AnalyticPlant, MujocoPlant  # noqa: E402

__all__ = ["ELECTRICS", "INTEGRATORS", "JOINT_STATE_INDEX", "MODELS_DIR", "ROBOT_XML",
           "ROTOR_MOUNTS", "SCENE_XML", "AnalyticPlant", "MujocoPlant", "build_spec",
           "qpos_from_state"]
