"""One closed-loop run by name: the plant registry and :func:`simulate`.

The library behind ``python -m flexjoint_mj.simulate`` (the command only parses,
dispatches and writes): :data:`PLANTS` maps a ``--plant`` name to a factory, and
:func:`simulate` runs a controller through a scenario on that plant and computes the
metrics of :mod:`flexjoint_mj.metrics`. On MuJoCo the run goes through the compiled
closed loop that MuJoCo-backed tuning runs (:func:`flexjoint_mj.twin.simulate_batch`
with ``plant="mujoco"``), so ``simulate`` shows exactly what ``tune --plant mujoco``
scored; a kind without a compiled law, and the analytic plant, run the independent
per-step loop of :mod:`flexjoint_mj.closed_loop`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.sensors import SensorSettings
from flexjoint_mj.trajectory import Trajectory

__all__ = ["PLANTS", "RunResult", "simulate", "result_dict"]


def _plant_mujoco(**kwargs):
    from flexjoint_mj.plant import MujocoPlant

    return MujocoPlant(**kwargs)


def _plant_analytic(**kwargs):
    from flexjoint_mj.plant import AnalyticPlant

    return AnalyticPlant(**kwargs)


PLANTS: Mapping[str, Callable[..., Any]] = {"mujoco": _plant_mujoco, "analytic": _plant_analytic}
"""Plant registry: ``--plant`` name to a factory taking the plant's keywords."""


@dataclasses.dataclass(frozen=True)
class RunResult:
    """One closed-loop run and its metrics.

    Attributes
    ----------
    label : str
        Name of the run (the controller's kind by default).
    trajectory : Trajectory
        The recorded run.
    metrics : Metrics
        :class:`flexjoint_mj.metrics.Metrics` of the run.
    """

    label: str
    trajectory: Trajectory
    metrics: Any


def simulate(controller, scenario, *, plant: str = "mujoco", disturbance=None,
             delay_s: float = 0.0, label: str | None = None,
             params: PlantParams | None = None, rotor_mount: str = "base",
             integrator: str = "auto", sensors: SensorSettings | None = None) -> RunResult:
    """Run one closed loop and return its trajectory and metrics.

    Parameters
    ----------
    controller : controller
        ``(q_ref, dq_ref, q, dq) -> u`` of any kind.
    scenario : Scenario
        :class:`flexjoint_mj.scenarios.Scenario`.
    plant : str
        A key of :data:`PLANTS`.
    disturbance : Disturbance or None
        :class:`flexjoint_mj.signals.Disturbance` added to the motor voltages.
    delay_s : float
        Transport delay of the measurement, s.
    label : str, optional
        Name of the run (default the controller's kind).
    params : PlantParams, optional
        The simulated plant's constants (default the paper's). The plant only: the
        controller's feed-forward, planned start and observer believe in its own model
        (:func:`flexjoint_mj.kinds.files.controller_model`; set it with
        :func:`~flexjoint_mj.kinds.files.with_model`), never in these.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits; ``"link"`` is a MuJoCo model.
    integrator : {"auto", "ark", "rk4"}
        The plant's integrator (default the adaptive scheme where it applies).
    sensors : SensorSettings, optional
        What the controller measures (:mod:`flexjoint_mj.sensors`); default ideal. Both
        loops read them the same way, before the delay line.

    Returns
    -------
    RunResult
        The trajectory's meta adds ``plant``, ``controller``, ``loop`` (``"compiled"``
        or ``"per-step"``), ``rotor_mount``, ``integrator``, ``plant_params`` (every
        constant of the simulated plant) and ``model_params`` (every constant of the
        controller's model); ``sensors`` holds the sensor settings.
    """
    from flexjoint_mj import closed_loop, metrics
    from flexjoint_mj.kinds.files import controller_model

    if plant not in PLANTS:
        raise ValueError(f"plant = {plant!r}: choose one of {', '.join(PLANTS)}")
    params = PAPER_PLANT if params is None else params
    if plant != "mujoco" and rotor_mount != "base":
        raise ValueError(
            f"rotor_mount = {rotor_mount!r} (rotor 2 on link 1) is a MuJoCo model; the "
            f"{plant} plant is the reduced model: use plant='mujoco'")
    trajectory = None
    if plant == "mujoco":
        trajectory = _compiled_run(controller, scenario, disturbance=disturbance,
                                   delay_s=delay_s, params=params, rotor_mount=rotor_mount,
                                   integrator=integrator, sensors=sensors)
    loop = "compiled"
    if trajectory is None:
        loop = "per-step"
        mount = {"rotor_mount": rotor_mount} if plant == "mujoco" else {}
        model = PLANTS[plant](params=params, control_period=scenario.control_period_s,
                              integrator=integrator, **mount)
        trajectory = closed_loop.run(model, controller, scenario,
                                     disturbance=disturbance, delay_s=delay_s, sensors=sensors)
        integrator = model.integrator
    label = label or getattr(controller, "kind", "controller")
    meta = dict(trajectory.meta, plant=plant, controller=label, loop=loop,
                rotor_mount=rotor_mount, integrator=trajectory.meta.get("integrator", integrator),
                plant_params=params.to_dict(),
                model_params=controller_model(controller).to_dict())
    trajectory = dataclasses.replace(trajectory, meta=meta)
    return RunResult(label, trajectory, metrics.compute_metrics(trajectory))


def _compiled_run(controller, scenario, *, disturbance, delay_s, params, rotor_mount,
                  integrator, sensors) -> Trajectory | None:
    """The run in the compiled MuJoCo loop, recorded as the per-step loop records it.

    None for a controller the compiled loop cannot run (no batch of its kind, or a
    kind without a compiled law).
    """
    from flexjoint_mj.closed_loop import DIVERGENCE_NORM, fuzzy_inputs
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    try:
        batch = ControllerBatch.from_controllers([controller])
    except (AttributeError, TypeError, ValueError):
        return None
    if batch.law().compiled is None:
        return None
    result = simulate_batch(batch, scenario, disturbance=disturbance, delay_s=delay_s,
                            params=params, record=True, threads=1, plant="mujoco",
                            rotor_mount=rotor_mount, integrator=integrator, sensors=sensors)
    run = result.trajectory(0)
    failed = bool(result.failed[0])
    stop_time = float(result.failure_time_s[0]) if failed else None
    meta = {
        "scenario_description": scenario.description,
        "duration_s": scenario.duration_s,
        "control_period_s": scenario.control_period_s,
        "samples": int(run.time_s.size),
        "delay_s": float(delay_s),
        "delay_steps": result.meta["delay_steps"],
        "disturbance": result.meta["disturbance"],
        "feedforward": batch.feedforward,
        "integral_gain": batch.integral_rows()[0].tolist(),
        "sensors": result.meta["sensors"],
        "start": scenario.start,
        "clipped_periods": int(result.clipped[0]),
        "voltage_limit": params.voltage_limit,
        "plant": "MujocoPlant",
        "controller": getattr(controller, "__qualname__", type(controller).__name__),
        "stop_reason": (f"state diverged at t = {stop_time:.6g} s (norm exceeds "
                        f"{DIVERGENCE_NORM:g} or is not finite)" if failed else None),
        "stop_time_s": stop_time,
        "integrator": result.meta["integrator"],
        "evaluations": float(result.evaluations[0]),
    }
    inputs = fuzzy_inputs(controller, run.q_ref, run.dq_ref, run.measured)
    return dataclasses.replace(run, meta=meta, fuzzy_inputs=inputs)


def result_dict(run: RunResult, *, plant: str, source: str,
                plant_file: str | None = None,
                model_file: str | None = None) -> dict[str, Any]:
    """Return the JSON record of one run (the keys ``simulate --json`` promises).

    Parameters
    ----------
    run : RunResult
        The run.
    plant : str
        The plant's name.
    source : str
        Where the controller came from (a file, a preset, a shipped tuning).
    plant_file : str, optional
        The plant file the plant's constants came from (None: the paper's plant).
    model_file : str, optional
        The plant file the controller's model came from (``--model-params``; None: the
        controller's own).

    Returns
    -------
    dict
        ``scenario``, ``controller``, ``plant``, ``mrse``, ``max_abs_error``,
        ``peak_voltage``, ``duration``, ``samples``, ``diverged``,
        ``controller_source``, ``plant_file``, ``model_file``, ``metrics`` and ``meta``.
    """
    trajectory, values = run.trajectory, run.metrics.to_dict()
    return {
        "scenario": trajectory.scenario,
        "controller": run.label,
        "plant": plant,
        "mrse": values["mrse"],
        "max_abs_error": values["max_abs_error"],
        "peak_voltage": values["peak_voltage"],
        "duration": float(trajectory.time_s[-1] - trajectory.time_s[0]),
        "samples": int(trajectory.time_s.size),
        "diverged": trajectory.diverged,
        "controller_source": source,
        "plant_file": plant_file,
        "model_file": model_file,
        "metrics": values,
        "meta": trajectory.meta,
    }
