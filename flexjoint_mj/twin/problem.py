"""What a batch of closed loops needs, as plain arrays shared by both twin back ends.

:func:`prepare` validates the arguments of :func:`flexjoint_mj.twin.simulate_batch`
once and evaluates everything that does not depend on the plant state before the
loop starts (reference, disturbance, the kind's per-sample input such as a PD's
gravity voltage, initial states, plant rows), so that the compiled kernel and the
numpy reference run the very same inputs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flexjoint_mj.closed_loop import DIVERGENCE_NORM, scenario_feedforward
from flexjoint_mj.feedforward import is_adaptive
from flexjoint_mj.integration import resolve_integrator
from flexjoint_mj.kinds.base import TwinLaw
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant
from flexjoint_mj.scenarios import Scenario
from flexjoint_mj.sensors import IDEAL, SensorSettings, noise_samples
from flexjoint_mj.signals import disturbance_samples, whole_periods
from flexjoint_mj.twin.controllers import ControllerBatch
from flexjoint_mj.twin.plant_kernels import pack_params

__all__ = ["Problem", "prepare", "DEFAULT_TIMESTEP_S", "PLANT_MODELS", "ROTOR_MOUNTS"]

DEFAULT_TIMESTEP_S = 5e-4  # s, RK4 step of the plants (docs/model.md, time steps)
PLANT_MODELS = ("twin", "mujoco")
"""What a batch simulates: the reduced model compiled (``"twin"``) or MuJoCo's mechanics."""
ROTOR_MOUNTS = ("base", "link")  # as flexjoint_mj.plant.ROTOR_MOUNTS, without importing MuJoCo


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """The validated inputs of B closed loops (see :func:`prepare`).

    Attributes
    ----------
    controllers : ControllerBatch
        The controllers; ``controllers.rows()`` is the ``(B, dims)`` matrix.
    law : TwinLaw
        How their kind is evaluated (``controllers.law()``).
    scenario : Scenario
        Reference, initial angles, duration and control period.
    plants : tuple of PlantParams
        The simulated plant of each run (B entries).
    plant_rows : ndarray, shape (B, N_PARAMS)
        The same as kernel rows.
    x0 : ndarray, shape (B, 10)
        Initial states (at rest at the scenario's q0, springs relaxed).
    time_s : ndarray, shape (N + 1,)
        Sample times, s.
    q_ref, dq_ref : ndarray, shape (N + 1, 2)
        Reference at the samples, rad and rad/s.
    disturbance_v : ndarray, shape (N + 1, 2)
        Voltage added to the controller's at each sample, V.
    feedforward_v : ndarray, shape (N + 1, 2)
        The reference feed-forward added to the controllers' voltages, V (zeros when
        the batch has none; :mod:`flexjoint_mj.feedforward`).
    added_v : ndarray, shape (N + 1, 2)
        ``feedforward_v + disturbance_v``: what joins the controller's voltage before
        the plant's limit, summed as :func:`flexjoint_mj.closed_loop.run` sums it.
    kind_input_v : ndarray, shape (N + 1, 2)
        The kind's own per-sample input (:attr:`TwinLaw.kind_input`, e.g. a PD's
        gravity compensation), V; zeros for kinds without one.
    disturbance : object or None
        The disturbance description given (for records).
    delay_s : float
        Measurement delay, s.
    delay_steps : int
        The same in control periods.
    timestep_s : float
        RK4 step, s (``integrator == "rk4"``).
    substeps : int
        RK4 steps per control period.
    plant : str
        ``"twin"`` (the reduced model) or ``"mujoco"``.
    rotor_mount : str
        Where rotor 2 sits (``"base"``; ``"link"`` on MuJoCo only).
    integrator : str
        The scheme run: ``"ark"`` (adaptive IMEX) or ``"rk4"``.
    sensors : SensorSettings
        What the controllers measure (:mod:`flexjoint_mj.sensors`); ideal: the state.
    feedforward_model : PlantParams
        The model the feed-forward believes in (the controllers' own,
        ``controllers.model``, unless overridden); an adaptive feed-forward's estimators
        start from its motors (:mod:`flexjoint_mj.adaptation`).
    noise_rad : ndarray, shape (N + 1, 4)
        The sensors' angle noise at each sample, one realisation for every run
        (:func:`flexjoint_mj.sensors.noise_samples`; zeros without noise), rad.
    observer : ObserverDesign or None
        The controllers' observer (:mod:`flexjoint_mj.observer`), None without one.
    planned : ndarray, shape (N + 1, 12) or None
        With an observer: per sample the planned state (10) and the controllers' own
        feed-forward (2, V, without the disturbance).
    feedback : ndarray, shape (B, 2, 16) or None
        With an observer: each run's state (14) and integral (2) gains per joint.
    divergence_bound : float
        Euclidean norm of the state beyond which a run has diverged.
    variation_weight : float
        Weight of the voltage variation in the cost, rad/V.
    reversal_band_v : float
        Dead band of the reversal count, V.
    """

    controllers: ControllerBatch
    law: TwinLaw
    scenario: Scenario
    plants: tuple[PlantParams, ...]
    plant_rows: np.ndarray
    x0: np.ndarray
    time_s: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    disturbance_v: np.ndarray
    feedforward_v: np.ndarray
    added_v: np.ndarray
    kind_input_v: np.ndarray
    disturbance: Any
    delay_s: float
    delay_steps: int
    timestep_s: float
    substeps: int
    divergence_bound: float
    variation_weight: float
    reversal_band_v: float
    plant: str = "twin"
    rotor_mount: str = "base"
    integrator: str = "ark"
    sensors: SensorSettings = IDEAL
    feedforward_model: PlantParams = PAPER_PLANT
    noise_rad: np.ndarray | None = None
    observer: Any = None
    planned: np.ndarray | None = None
    feedback: np.ndarray | None = None

    @property
    def adaptive(self) -> bool:
        """Whether the controllers' feed-forward identifies the motors online."""
        return is_adaptive(self.controllers.feedforward)

    @property
    def runs(self) -> int:
        """Number of closed loops B."""
        return self.controllers.size

    @property
    def steps(self) -> int:
        """Number of control periods N."""
        return self.time_s.shape[0] - 1


def prepare(controllers: ControllerBatch, scenario: Scenario, *, disturbance=None,
            delay_s: float = 0.0, params: PlantParams | Sequence[PlantParams] | None = None,
            timestep_s: float = DEFAULT_TIMESTEP_S,
            divergence_bound: float = DIVERGENCE_NORM, variation_weight: float = 0.0,
            reversal_band_v: float = 0.5,
            feedforward_model: PlantParams | None = None, plant: str = "twin",
            rotor_mount: str = "base", integrator: str = "auto",
            sensors: SensorSettings | None = None) -> Problem:
    """Return the validated, pre-evaluated inputs of a batch of closed loops.

    Parameters are those of :func:`flexjoint_mj.twin.simulate_batch`.

    Returns
    -------
    Problem

    Raises
    ------
    ValueError
        On any invalid argument; the message names it and says how to fix it.
    """
    if not isinstance(controllers, ControllerBatch):
        raise ValueError(
            f"controllers is a {type(controllers).__name__}: give a "
            "flexjoint_mj.twin.ControllerBatch"
        )
    if not isinstance(scenario, Scenario):
        raise ValueError(
            f"scenario is a {type(scenario).__name__}: give a flexjoint_mj.scenarios.Scenario"
        )
    if plant not in PLANT_MODELS:
        raise ValueError(f"plant = {plant!r}: choose one of {', '.join(map(repr, PLANT_MODELS))}")
    if rotor_mount not in ROTOR_MOUNTS:
        raise ValueError(
            f"rotor_mount = {rotor_mount!r}: choose one of {', '.join(map(repr, ROTOR_MOUNTS))}")
    if plant == "twin" and rotor_mount != "base":
        raise ValueError(
            "rotor_mount = 'link' (rotor 2 on link 1) is a MuJoCo model; the twin is the reduced "
            "model with both rotors on the base: use plant='mujoco' (--plant mujoco)")
    period = scenario.control_period_s
    timestep_s = float(timestep_s)
    if not (math.isfinite(timestep_s) and 0.0 < timestep_s <= period):
        raise ValueError(
            f"timestep_s = {timestep_s!r}: the RK4 step must be finite, > 0 and at most the "
            f"control period ({period!r} s)"
        )
    try:
        substeps = whole_periods("control period", period, timestep_s)
    except ValueError:
        raise ValueError(
            f"impossible time step: timestep_s = {timestep_s!r} s does not divide the control "
            f"period {period!r} s into whole RK4 steps"
        ) from None
    steps = scenario.n_steps
    delay_steps = scenario.delay_steps(delay_s)
    bound = float(divergence_bound)
    if not (math.isfinite(bound) and bound > 0.0):
        raise ValueError(f"divergence_bound = {divergence_bound!r}: must be finite and > 0")
    weight = float(variation_weight)
    if not (math.isfinite(weight) and weight >= 0.0):
        raise ValueError(f"variation_weight = {variation_weight!r}: must be finite and >= 0 rad/V")
    band = float(reversal_band_v)
    if not (math.isfinite(band) and band > 0.0):
        raise ValueError(f"reversal_band_v = {reversal_band_v!r}: must be finite and > 0 V")
    sensors = IDEAL if sensors is None else sensors
    if not isinstance(sensors, SensorSettings):
        raise ValueError(f"sensors is a {type(sensors).__name__}: give "
                         "flexjoint_mj.sensors.SensorSettings or None (ideal)")

    runs = controllers.size
    plants = _plants(params, runs)
    integrator = resolve_integrator(integrator, [p.coulomb_eps for p in {id(p): p for p in
                                                                         plants}.values()])
    # The same sampling and checks as closed_loop.run.
    time_s, q_ref, dq_ref = scenario.sampled_reference()
    disturbance_v = disturbance_samples(disturbance, time_s)
    if disturbance_v is None:
        disturbance_v = np.zeros((steps + 1, 2))
    law = controllers.law()
    kind_input_v = law.joint_inputs(q_ref, dq_ref)
    # The controllers' own model unless the caller overrides it; never the simulated plant.
    feedforward_model = (controllers.model if feedforward_model is None
                         else check_plant(feedforward_model, "feedforward_model"))
    feedforward_v = scenario_feedforward(controllers.feedforward, scenario, feedforward_model)
    # A swarm shares one plant object: evaluate each distinct plant once.
    distinct = {id(p): p for p in plants}
    initial = {key: scenario.initial_state(p) for key, p in distinct.items()}
    packed = {key: pack_params(p) for key, p in distinct.items()}
    x0 = np.stack([initial[id(p)] for p in plants])
    plant_rows = np.stack([packed[id(p)] for p in plants])
    arrays = dict(plant_rows=plant_rows, x0=x0, time_s=time_s, q_ref=q_ref, dq_ref=dq_ref,
                  disturbance_v=disturbance_v, feedforward_v=feedforward_v,
                  added_v=feedforward_v + disturbance_v, kind_input_v=kind_input_v,
                  noise_rad=noise_samples(sensors, steps + 1))
    design = _observer_arrays(controllers, scenario, feedforward_model, feedforward_v, arrays)
    for name, array in arrays.items():
        array = np.ascontiguousarray(array, dtype=np.float64)
        array.setflags(write=False)
        arrays[name] = array
    return Problem(controllers=controllers, law=law, scenario=scenario, plants=plants,
                   disturbance=disturbance, delay_s=float(delay_s), delay_steps=delay_steps,
                   timestep_s=timestep_s, substeps=substeps, divergence_bound=bound,
                   variation_weight=weight, reversal_band_v=band, plant=plant,
                   rotor_mount=rotor_mount, integrator=integrator, sensors=sensors,
                   feedforward_model=feedforward_model, observer=design, **arrays)


def _observer_arrays(controllers: ControllerBatch, scenario: Scenario, model: PlantParams,
                     feedforward_v: np.ndarray, arrays: dict[str, np.ndarray]) -> Any:
    """The batch's observer design (None without one); its arrays go into ``arrays``."""
    feedback = controllers.feedback_rows(model, scenario.control_period_s)
    if feedback is None:
        return None
    from flexjoint_mj.observer import observer_design, planned_states

    planned = planned_states(controllers.feedforward, scenario, model)
    arrays.update(planned=np.hstack([planned, feedforward_v]), feedback=feedback)
    return observer_design(model, scenario.control_period_s, controllers.observer)


def _plants(params, runs: int) -> tuple[PlantParams, ...]:
    if params is None:
        return (PAPER_PLANT,) * runs
    if isinstance(params, PlantParams):
        return (params,) * runs
    try:
        plants = tuple(params)
    except TypeError:
        raise ValueError(
            f"params is a {type(params).__name__}: give PlantParams or a sequence of them"
        ) from None
    if len(plants) != runs:
        raise ValueError(
            f"params has {len(plants)} entries for {runs} controllers: give one PlantParams "
            "for all runs or exactly one per run"
        )
    for index, plant in enumerate(plants):
        if not isinstance(plant, PlantParams):
            raise ValueError(f"params[{index}] is a {type(plant).__name__}: give PlantParams")
    return plants

