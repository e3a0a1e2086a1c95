"""Would a controller go on a motor? The figures a deployable controller is judged by.

A control engineer accepts a tracking controller when it is accurate, its voltages
are smooth, its figure does not hang on rounding and it survives the plant being
other than believed. :func:`tracking_figures` measures each of those for one
controller, on the plants and loops that make them independent of the tuner:

* ``mujoco``: the compiled closed loop around MuJoCo (what ``simulate`` runs), the
  default integration: MRSE, max |e| after :data:`SETTLE_S`, voltage reversals per
  motor (:data:`REVERSAL_BAND_V` dead band), total variation per motor, periods at
  the voltage limit after :data:`SETTLE_S`;
* ``fine_step``: MuJoCo per step (:func:`flexjoint_mj.closed_loop.run`) with fixed
  0.1 ms RK4, a second integration five times finer than the first releases' step;
* ``holding``: the same reference from the holding equilibrium (max |e| over the run);
* ``twin`` and ``nudges``: the twin on the nominal plant and on plants whose
  stiffness is scaled by ``1 + i·1e-9`` (physically identical): their spread;
* ``draws``: the twin on plant draws with every constant but the geometry in error,
  the feed-forward keeping the nominal model: the median MRSE;
* ``references``: references the tunings never saw (:func:`unseen_scenarios`).

:func:`sine_figures` and :func:`setpoint_figures` give the other scenarios' figures.
No printing and no files: ``scripts/deployable_targets.py`` prints them, and the tests
check the shipped tunings against :data:`TRACKING_TARGETS` with them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from flexjoint_mj import uncertainty
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.scenarios import (
    JointReference,
    Scenario,
    SinePath,
    SmoothMovePath,
    get_scenario,
    with_start,
)
from flexjoint_mj.twin import ControllerBatch, simulate_batch

__all__ = ["SETTLE_S", "REVERSAL_BAND_V", "NUDGES", "TRACKING_TARGETS", "SENSOR_TARGETS",
           "unseen_scenarios",
           "loop_figures", "tracking_figures", "sine_figures", "setpoint_figures"]

SETTLE_S = 0.5
"""Time after which max |e| and saturation are judged, s (the start's transient)."""

REVERSAL_BAND_V = 0.5
"""Dead band of a voltage reversal, V: a sign change counts once it exceeds ±0.5 V."""

NUDGES = 8
"""Physically identical plants (stiffness × (1 + i·1e-9), i = 1..8) beside the nominal."""

TRACKING_TARGETS = {
    "mrse_rad": 2e-3, "max_error_after_settle_rad": 5e-3, "reversals_per_motor": 10,
    "total_variation_v_per_motor": 300.0, "saturated_periods_after_settle": 0,
    "mujoco_twin_gap": 0.01, "nudge_spread": 0.05, "draws_median_mrse_rad": 6e-3,
    "unseen_mrse_rad": 5e-3,
}
"""What a deployable tracking controller must reach (docs/deployable-control.md)."""

SENSOR_TARGETS = {"mrse_rad": 3e-3, "reversals_per_motor": 15,
                  "total_variation_v_per_motor": 400.0}
"""What it must keep through the realistic sensors (``through_sensors``), per 10 s."""


def unseen_scenarios() -> tuple[Scenario, ...]:
    """Return references no shipped tuning was tuned on: other smooth moves, slow sines.

    All start at rest at their reference's initial angle, 10 s at 1 kHz.
    """
    moves = Scenario(
        name="other-moves",
        description="other smooth rest-to-rest moves: joint 1 0 -> 0.5 -> -0.3, "
                    "joint 2 0 -> 0.4 -> 0.1 rad",
        q0=(0.0, 0.0),
        reference=JointReference(
            SmoothMovePath(times_s=(0.5, 3.0, 5.0, 8.0), positions_rad=(0.0, 0.5, 0.5, -0.3)),
            SmoothMovePath(times_s=(1.5, 3.5, 6.0, 8.5), positions_rad=(0.0, 0.4, 0.4, 0.1))))
    slow = Scenario(
        name="slow-sines",
        description="0.3 rad sines at 0.5 and 0.3 rad/s from rest at 0",
        q0=(0.0, 0.0),
        reference=JointReference(SinePath(amplitude=0.3, omega=0.5),
                                 SinePath(amplitude=0.3, omega=0.3)))
    return (moves, slow)


def loop_figures(result, index: int, *, settle_s: float = SETTLE_S,
                 voltage_limit_v: float = PAPER_PLANT.voltage_limit) -> dict[str, Any]:
    """Return one recorded run's figures from a :class:`~flexjoint_mj.twin.BatchResult`.

    Returns
    -------
    dict
        ``mrse_rad``, ``max_error_after_settle_rad``, ``max_error_rad``,
        ``reversals_per_motor`` (list), ``total_variation_v_per_motor`` (list),
        ``saturated_periods_after_settle``, ``failed``.
    """
    trajectory = result.trajectory(index)
    after = trajectory.time_s >= settle_s
    error = np.abs(trajectory.error)
    # The last row repeats the last period's voltage: judge the N held periods only.
    held = np.abs(trajectory.voltage[:-1])
    saturated = np.any(held >= voltage_limit_v, axis=1) & after[:-1]
    return {"mrse_rad": float(result.mrse[index]),
            "max_error_after_settle_rad": float(np.max(error[after])),
            "max_error_rad": float(np.max(error)),
            "reversals_per_motor": [int(v) for v in result.reversals[index]],
            "total_variation_v_per_motor": [float(v) for v in result.total_variation[index]],
            "saturated_periods_after_settle": int(np.count_nonzero(saturated)),
            "failed": bool(result.failed[index])}


def _run(controller: Any, scenario: Scenario, *, plant: str = "twin",
         params: PlantParams | Sequence[PlantParams] | None = None, record: bool = True,
         count: int = 1, **options) -> Any:
    batch = ControllerBatch.from_controllers([controller] * count)
    return simulate_batch(batch, scenario, params=params, record=record, plant=plant,
                          reversal_band_v=REVERSAL_BAND_V, **options)


def tracking_figures(controller: Any, scenario: Scenario | None = None, *,
                     draws: int = 200, draw_seed: int = 2026, spread: float = 0.2,
                     sensors: Any = None) -> dict[str, Any]:
    """Return every figure of a tracking controller (see the module docstring).

    Parameters
    ----------
    controller : controller
        With its own feed-forward setting.
    scenario : Scenario, optional
        The tracking scenario (default ``get_scenario("tracking")``).
    draws : int
        Plant draws of the parameter-error figure (0: skip it).
    draw_seed : int
        Their generator's seed.
    spread : float
        Their relative error, uniform in ``[1 - spread, 1 + spread]``.
    sensors : SensorSettings, optional
        Measure through these sensors too (``through_sensors``), on MuJoCo per step.

    Returns
    -------
    dict
        ``mujoco``, ``fine_step``, ``holding`` (figures of :func:`loop_figures`, or
        ``mrse_rad`` and ``max_error_after_settle_rad`` for ``fine_step``), ``twin``,
        ``mujoco_twin_gap``, ``nudge_mrse_rad`` (list), ``nudge_spread``,
        ``draws_median_mrse_rad``, ``references`` (name to figures) and, with
        ``sensors``, ``through_sensors``.
    """
    from flexjoint_mj.closed_loop import run
    from flexjoint_mj.metrics import compute_metrics
    from flexjoint_mj.plant import MujocoPlant

    scenario = get_scenario("tracking") if scenario is None else scenario
    figures: dict[str, Any] = {}
    figures["mujoco"] = loop_figures(_run(controller, scenario, plant="mujoco"), 0)
    fine = run(MujocoPlant(timestep=1e-4, integrator="rk4"), controller, scenario)
    after = fine.time_s >= SETTLE_S
    figures["fine_step"] = {"mrse_rad": float(compute_metrics(fine).mrse),
                            "max_error_after_settle_rad":
                                float(np.max(np.abs(fine.error[after])))}
    figures["holding"] = loop_figures(_run(controller, with_start(scenario, "holding"),
                                           plant="mujoco"), 0)
    k1, k2 = PAPER_PLANT.K
    plants = [PAPER_PLANT] + [dataclasses.replace(PAPER_PLANT, K=(k1 * (1.0 + i * 1e-9),
                                                                  k2 * (1.0 + i * 1e-9)))
                              for i in range(1, NUDGES + 1)]
    nudged = _run(controller, scenario, params=plants, count=len(plants), record=False)
    twin = float(nudged.mrse[0])
    figures["twin"] = {"mrse_rad": twin}
    figures["mujoco_twin_gap"] = abs(figures["mujoco"]["mrse_rad"] / twin - 1.0)
    figures["nudge_mrse_rad"] = [float(v) for v in nudged.mrse]
    figures["nudge_spread"] = float(np.max(nudged.mrse) / np.min(nudged.mrse) - 1.0)
    if draws:
        _, drawn = uncertainty.draw_plants(draws, spread, draw_seed, PAPER_PLANT,
                                           uncertainty.ALL_BUT_GEOMETRY)
        sample = _run(controller, scenario, params=list(drawn), count=draws, record=False)
        figures["draws_median_mrse_rad"] = float(np.median(sample.mrse))
    figures["references"] = {
        case.name: loop_figures(_run(controller, case, plant="mujoco"), 0)
        for case in unseen_scenarios()}
    if sensors is not None:
        from flexjoint_mj.metrics import sign_changes, total_variation

        sensed = run(MujocoPlant(), controller, scenario, sensors=sensors)
        figures["through_sensors"] = {
            "mrse_rad": float(compute_metrics(sensed).mrse),
            "reversals_per_motor": [int(v) for v in sign_changes(sensed.voltage,
                                                                 REVERSAL_BAND_V)],
            "total_variation_v_per_motor": [float(v) for v in
                                            total_variation(sensed.voltage)]}
    return figures


def sine_figures(controller: Any, *, last_s: float = 1.0) -> dict[str, Any]:
    """Return the sine scenario's figures on MuJoCo: those of :func:`loop_figures` and
    ``mean_error_last_s_rad``, the mean |e| over the last ``last_s`` seconds (both joints)."""
    scenario = get_scenario("sine")
    result = _run(controller, scenario, plant="mujoco")
    figures = loop_figures(result, 0)
    trajectory = result.trajectory(0)
    last = trajectory.time_s >= trajectory.time_s[-1] - last_s
    figures["mean_error_last_s_rad"] = float(np.mean(np.abs(trajectory.error[last])))
    return figures


def setpoint_figures(controller: Any, *, settle_band: float = 0.02) -> dict[str, Any]:
    """Return the set point's figures on MuJoCo: those of :func:`loop_figures`, the time
    both joints have settled into the ``settle_band`` × step band for good
    (``settled_s``, None if they do not) and the voltage reversals per motor after it
    (``reversals_after_settling_per_motor``, None if they do not settle)."""
    from flexjoint_mj.metrics import sign_changes

    scenario = get_scenario("setpoint")
    result = _run(controller, scenario, plant="mujoco")
    figures = loop_figures(result, 0)
    trajectory = result.trajectory(0)
    step = np.abs(trajectory.q_ref[-1] - trajectory.state[0, :2])
    outside = np.any(np.abs(trajectory.error) > settle_band * step, axis=1)
    last_out = np.flatnonzero(outside)
    settled = 0 if last_out.size == 0 else int(last_out[-1]) + 1
    figures["settled_s"] = (None if settled >= trajectory.time_s.size
                            else float(trajectory.time_s[settled]))
    after = trajectory.voltage[settled:]
    figures["reversals_after_settling_per_motor"] = (
        [int(v) for v in sign_changes(after, REVERSAL_BAND_V)] if len(after) >= 2 else None)
    return figures
