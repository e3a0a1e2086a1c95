"""Tuning a controller with the swarm on the twin or on MuJoCo (the paper's Simulation 3).

:func:`tune_controller` is the computation behind ``python -m flexjoint_mj.tune``:
the swarm of :func:`flexjoint_mj.pso.minimize` moves in the unit box of the kind's
search space (:mod:`flexjoint_mj.search_space`), each particle is decoded into a
controller, the whole swarm runs as one batch of closed loops, and a particle's cost
is the objective's (:mod:`flexjoint_mj.objectives`; +inf for a run that diverged).
The batch runs on the twin (the reduced model, ``plant="twin"``) or on MuJoCo's own
mechanics (``plant="mujoco"``, either rotor mount), both in the compiled loop of
:func:`flexjoint_mj.twin.simulate_batch`. Any registered controller kind can be tuned;
its options (the IT2 reducer, the PD's gravity compensation) are passed through. No
printing here: progress goes through the ``callback`` of
:func:`flexjoint_mj.pso.minimize`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj.closed_loop import run
from flexjoint_mj.cluster import row_chunks
from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain, has_integral
from flexjoint_mj.jsonutil import json_number
from flexjoint_mj.kinds.files import with_feedforward, with_integral, with_model, with_observer
from flexjoint_mj.kinds.registry import get_kind
from flexjoint_mj.metrics import compute_metrics
from flexjoint_mj.objectives import Objective, paper_objective
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant
from flexjoint_mj.pso import (
    PAPER_C1,
    PAPER_C2,
    PAPER_ITERATIONS,
    PAPER_PARTICLES,
    PSOResult,
    minimize,
)
from flexjoint_mj.scenarios import Scenario
from flexjoint_mj.sensors import IDEAL, SensorSettings
from flexjoint_mj.twin.api import simulate_batch
from flexjoint_mj.twin.controllers import ControllerBatch

__all__ = ["TuneResult", "tune_controller", "make_objective", "objective_terms",
           "build_controller", "mujoco_mrse", "SwarmSetup", "evaluate_rows"]


@dataclasses.dataclass(frozen=True, eq=False)
class TuneResult:
    """The outcome of :func:`tune_controller`.

    Attributes
    ----------
    kind : str
        Controller kind.
    point : ndarray, shape (dims,)
        Best point of the unit box.
    vector : ndarray, shape (dims,)
        The same as a contract vector.
    controller : controller
        The same as a per-step controller (what ``--out`` writes).
    pso : PSOResult
        The swarm's result: best cost (the twin's MRSE, rad), history, evaluations.
    space : search space
        The box that was searched.
    """

    kind: str
    point: np.ndarray
    vector: np.ndarray
    controller: Any
    pso: PSOResult
    space: Any


def build_controller(kind: str, vector, **options: Any) -> Any:
    """Return the per-step controller of a contract vector.

    Parameters
    ----------
    kind : str
        Controller kind.
    vector : array_like, shape (dims,)
        Contract vector (30 T1, 42 IT2, ``[kp1, kd1, kp2, kd2]`` PD, ...).
    **options
        The kind's options (``type_reduction``, ``gravity_compensation``, ...).

    Returns
    -------
    controller
    """
    spec = get_kind(kind)
    return spec.from_vector(vector, **spec.option_values(**options))


def _scenarios(scenario: Scenario | Sequence[Scenario]) -> tuple[Scenario, ...]:
    scenarios = (scenario,) if isinstance(scenario, Scenario) else tuple(scenario)
    if not scenarios or not all(isinstance(s, Scenario) for s in scenarios):
        raise ValueError("give a Scenario or a non-empty sequence of them")
    return scenarios


@dataclasses.dataclass(frozen=True, eq=False)
class SwarmSetup:
    """What every cost evaluation of one swarm shares (sent once to each cluster worker).

    Attributes
    ----------
    kind : str
        Controller kind of the search space.
    scenarios : tuple of Scenario
        The closed loops whose costs are averaged.
    plants : tuple of PlantParams
        The plants each particle runs on (:meth:`~flexjoint_mj.objectives.Objective.plants`).
    nominal : PlantParams
        The nominal plant the objective's plants are made from.
    options : dict
        The kind's options the twin evaluates (but ``model``, which is :attr:`model`).
    feedforward : str
        The controllers' reference feed-forward.
    objective : Objective
        How runs' costs make a particle's cost.
    disturbance : object or None
        Pulse disturbance of the voltages.
    delay_s : float
        Measurement delay, s.
    threads : int or None
        Twin worker threads (None: all of this process's).
    plant : {"twin", "mujoco"}
        Where the particles run (:func:`~flexjoint_mj.twin.simulate_batch`'s ``plant``).
    rotor_mount : {"base", "link"}
        Where rotor 2 sits (``"link"``: MuJoCo only).
    integrator : {"auto", "ark", "rk4"}
        The plant's integrator.
    sensors : SensorSettings
        What the controllers measure (:mod:`flexjoint_mj.sensors`; default ideal).
    integral_gain : (float, float)
        The controllers' integral gains, V/(rad·s), fixed, not searched
        (:mod:`flexjoint_mj.integral`; default none).
    model : PlantParams
        The plant the controllers believe in (their feed-forward's, planned start's,
        ...; a PD's gravity compensation's), the same on every plant they run on.
    observer : ObserverSettings or None
        The controllers' observer (:mod:`flexjoint_mj.observer`; default none).
    """

    kind: str
    scenarios: tuple
    plants: tuple
    nominal: PlantParams
    options: dict
    feedforward: str
    objective: Objective
    disturbance: Any
    delay_s: float
    threads: int | None
    plant: str = "twin"
    rotor_mount: str = "base"
    integrator: str = "auto"
    sensors: SensorSettings = IDEAL
    integral_gain: tuple[float, float] = NO_INTEGRAL
    model: PlantParams = PAPER_PLANT
    observer: Any = None


def evaluate_rows(rows: tuple[np.ndarray, np.ndarray | None], setup: SwarmSetup) -> np.ndarray:
    """Return the costs of particle rows: the swarm's cost.

    The one function both the in-process swarm and a cluster's chunks call: each row's
    cost depends on that row alone, so any split of a swarm into chunks of rows gives
    the same costs. Without caps every scenario runs as one batch of all rows on all
    plants. With caps the runs go scenario by scenario, plant by plant, each capped
    where it would leave its particle's cost above the cap
    (:meth:`flexjoint_mj.objectives.Objective.run_cap`), and a particle whose runs so
    far already do stops there: rows whose cost can still beat their cap get the
    costs of full runs, the others a lower bound above their cap.

    Parameters
    ----------
    rows : tuple of (ndarray, ndarray or None)
        Contract vectors ``(P, dims)`` and each row's cap ``(P,)`` (the lowest cost
        the particle has had, rad), or None for no caps.
    setup : SwarmSetup
        The swarm's fixed set-up.

    Returns
    -------
    ndarray, shape (P,)
        Costs, rad (lower bounds, above the cap, for rows that stopped).
    """
    vectors, caps = rows
    objective, plants = setup.objective, setup.plants
    count, group = vectors.shape[0], len(plants)
    costs = np.zeros((count, len(setup.scenarios), group))
    if caps is None:
        # Particle-major: run i·G + g is particle i on plant g.
        batch = ControllerBatch(setup.kind, np.repeat(vectors, group, axis=0),
                                feedforward=setup.feedforward, model=setup.model,
                                observer=setup.observer,
                                integral_gain=setup.integral_gain, **setup.options)
        params = plants * count if group > 1 else plants[0]
        for s, case in enumerate(setup.scenarios):
            costs[:, s] = _batch_costs(batch, case, params, None, setup).reshape(count, group)
        return objective.cost(costs)
    for s, case in enumerate(setup.scenarios):
        for g, params in enumerate(plants):
            run_caps = objective.run_cap(costs, s, g, caps)
            alive = np.flatnonzero(run_caps >= 0.0)
            if alive.size == 0:
                return objective.cost(costs)
            batch = ControllerBatch(setup.kind, vectors[alive], feedforward=setup.feedforward,
                                    model=setup.model, integral_gain=setup.integral_gain,
                                    observer=setup.observer,
                                    **setup.options)
            costs[alive, s, g] = _batch_costs(batch, case, params, run_caps[alive], setup)
    return objective.cost(costs)


def _batch_costs(batch: ControllerBatch, scenario: Scenario, params, caps,
                 setup: SwarmSetup) -> np.ndarray:
    """The objective's per-run costs of one twin batch."""
    result = simulate_batch(batch, scenario, disturbance=setup.disturbance,
                            delay_s=setup.delay_s, params=params, threads=setup.threads,
                            cost_caps=caps, variation_weight=setup.objective.variation_weight,
                            reversal_band_v=setup.objective.reversal_band_v, plant=setup.plant,
                            rotor_mount=setup.rotor_mount, integrator=setup.integrator,
                            sensors=setup.sensors)
    return np.array(result.cost)


def _warm_up(setup: SwarmSetup) -> None:
    """Compile (or load) the kernels of ``setup`` with one short run, on a worker."""
    from flexjoint_mj.scenarios import with_duration

    scenario = setup.scenarios[0]
    # The shortest run that still passes the measurement delay: the same kernels.
    periods = 2 + scenario.delay_steps(setup.delay_s)
    short = with_duration(scenario, periods * scenario.control_period_s)
    space = get_kind(setup.kind).search_space()
    vectors = space.decode(np.full((1, space.lower.size), 0.5))
    evaluate_rows((vectors, None), dataclasses.replace(setup, scenarios=(short,)))


def make_objective(space: Any, scenario: Scenario | Sequence[Scenario], *,
                   objective: Objective | None = None, disturbance=None,
                   delay_s: float = 0.0, options: Mapping[str, Any] | None = None,
                   feedforward: str = "none", params: PlantParams | None = None,
                   threads: int | None = None, bounded: bool = False,
                   executor: Any = None, plant: str = "twin", rotor_mount: str = "base",
                   integrator: str = "auto", sensors: SensorSettings | None = None,
                   integral_gain: Any = NO_INTEGRAL,
                   model: PlantParams | None = None,
                   observer: Any = None) -> Callable[[np.ndarray], np.ndarray]:
    """Return the swarm's cost: unit-box points ``(P, dims)`` to costs ``(P,)``, rad.

    Parameters are those of :func:`tune_controller` (``options`` are the options the
    twin evaluates, as given); with ``bounded``, row ``i`` of every call is taken to be
    the same particle (as :func:`flexjoint_mj.pso.minimize` passes them) and each of its
    runs is capped where it could no longer make row ``i`` better than the lowest cost
    it has had (:meth:`flexjoint_mj.objectives.Objective.run_cap`). With an
    ``executor`` (:mod:`flexjoint_mj.cluster`) each call's rows are split into chunks
    of whole particles that :func:`evaluate_rows` runs where the executor puts them,
    the costs put back together in row order: the same numbers as without.
    """
    objective = paper_objective() if objective is None else objective
    scenarios = _scenarios(scenario)
    nominal = PAPER_PLANT if params is None else params
    options, model = _model_option(options, model, nominal)
    setup = SwarmSetup(kind=space.kind, scenarios=scenarios, plants=objective.plants(nominal),
                       nominal=nominal, options=options, feedforward=feedforward,
                       objective=objective, disturbance=disturbance, delay_s=delay_s,
                       threads=threads, plant=plant, rotor_mount=rotor_mount,
                       integrator=integrator, sensors=IDEAL if sensors is None else sensors,
                       integral_gain=check_integral_gain(integral_gain), model=model,
                       observer=observer)
    best: dict[str, np.ndarray | None] = {"costs": None}
    if executor is not None:
        # The workers use their own threads (one each on a local cluster).
        shared = executor.share(dataclasses.replace(setup, threads=executor.worker_threads))
        executor.warm(_warm_up, shared)

    def evaluate(points: np.ndarray) -> np.ndarray:
        vectors = space.decode(points)
        count = vectors.shape[0]
        caps = best["costs"]
        if not bounded or caps is None or caps.shape != (count,):
            caps = None
        if executor is None:
            costs = evaluate_rows((vectors, caps), setup)
        else:
            chunks = row_chunks(count, executor.chunk_count(count))
            items = [(vectors[part], None if caps is None else caps[part]) for part in chunks]
            costs = np.concatenate(executor.map(evaluate_rows, items, shared=shared))
        best["costs"] = costs if caps is None else np.fmin(caps, costs)
        return costs

    return evaluate


def _model_option(options: Mapping[str, Any] | None, model: PlantParams | None,
                  nominal: PlantParams) -> tuple[dict[str, Any], PlantParams]:
    """Options without ``model``, and the tuned controllers' model (default ``nominal``).

    A kind's ``model`` option (the PD's) is the controller's model, the one setting:
    given there it stands for ``model``, and the two may not disagree.
    """
    options = dict(options or {})
    given = options.pop("model", None)
    if given is not None and model is not None and given != model:
        raise ValueError("options['model'] and model name two different plants: the "
                         "controller's model is one setting (give model= alone)")
    model = model if model is not None else given if given is not None else nominal
    return options, check_plant(model)


def tune_controller(kind: str, scenario: Scenario | Sequence[Scenario], *,
                    particles: int = PAPER_PARTICLES,
                    iterations: int = PAPER_ITERATIONS, seed: int = 0,
                    c1: float = PAPER_C1, c2: float = PAPER_C2,
                    objective: Objective | None = None, disturbance=None,
                    delay_s: float = 0.0, options: Mapping[str, Any] | None = None,
                    feedforward: str = "none", params: PlantParams | None = None,
                    space: Any = None, threads: int | None = None,
                    checkpoint: str | os.PathLike | None = None,
                    callback: Callable | None = None, bounded: bool = True,
                    metadata: Any = None, executor: Any = None, plant: str = "twin",
                    rotor_mount: str = "base", integrator: str = "auto",
                    sensors: SensorSettings | None = None,
                    integral_gain: Any = NO_INTEGRAL,
                    model: PlantParams | None = None, observer: Any = None) -> TuneResult:
    """Tune a controller's whole vector by PSO on the twin or MuJoCo; return the best one.

    Parameters
    ----------
    kind : str
        Controller kind (t1: 30 tuned values, it2: 42, pd: 4; the rules stay fixed).
    scenario : Scenario or sequence of Scenario
        The closed loop(s) whose cost is minimised (their mean).
    particles, iterations : int
        Swarm size and iterations (the paper's 150 and 100, Simulation 3).
    seed : int
        Seed of the swarm's generator; the same seed gives the same result.
    c1, c2 : float
        Acceleration coefficients (the paper's 2.05 each).
    objective : Objective, optional
        What is minimised (:mod:`flexjoint_mj.objectives`); default the paper's MRSE.
    disturbance : Disturbance, optional
        Pulse disturbance added to the voltages (Simulation 4).
    delay_s : float
        Measurement delay, s (Simulation 5).
    options : mapping, optional
        The kind's options for the tuned controller (``{"type_reduction": "ekm"}``,
        ``{"gravity_compensation": True}``); its defaults otherwise. The swarm's twin
        evaluates them as the kind's ``fast_options`` say (IT2: every interval
        reducer as the exact one, the same numbers without iterating); on MuJoCo the
        swarm evaluates them as given.
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        The tuned controller's reference feed-forward (from its model).
    params : PlantParams, optional
        The nominal plant the swarm tunes on; default the paper's. The objective's
        nudges and draws are made from it.
    space : search space, optional
        The box; default the kind's (:func:`flexjoint_mj.search_space.search_space`).
    threads : int, optional
        Twin worker threads (default all).
    checkpoint : path, optional
        PSO checkpoint, resumed when it exists (:func:`flexjoint_mj.pso.minimize`).
    callback : callable, optional
        Per-iteration callback of :func:`flexjoint_mj.pso.minimize`.
    bounded : bool
        Stop each particle's runs as soon as they are certain to leave its cost above
        its personal best (``cost_caps`` of :func:`~flexjoint_mj.twin.simulate_batch`).
        The swarm only compares a new cost with that best, so it moves exactly as with
        full runs (a test checks it bit for bit); the costs of such particles, as the
        callback's ``mean_cost`` sees them, are then lower bounds. Off: every run to
        the end.
    metadata : JSON-ready data, optional
        The caller's description of the run, kept in the checkpoint and compared on
        resume (:func:`flexjoint_mj.pso.minimize`).
    executor : executor, optional
        Where each iteration's particles run, in chunks of whole particles
        (:mod:`flexjoint_mj.cluster`); default here, unchunked. The result is the same
        bit for bit.
    plant : {"twin", "mujoco"}
        Where the particles run: the twin (reduced model) or MuJoCo's mechanics
        (:func:`~flexjoint_mj.twin.simulate_batch`'s ``plant``).
    rotor_mount : {"base", "link"}
        Where rotor 2 sits (``"link"``: MuJoCo only).
    integrator : {"auto", "ark", "rk4"}
        The plant's integrator (default the adaptive scheme).
    sensors : SensorSettings, optional
        What the controllers measure in every run (:mod:`flexjoint_mj.sensors`: encoder
        counts, a filtered speed, noise of one seed); default ideal, the exact state.
    integral_gain : (float, float)
        Integral gains of the tuned controllers, V/(rad·s), held fixed while the swarm
        tunes the kind's vector (:mod:`flexjoint_mj.integral`); default none.
    model : PlantParams, optional
        The plant the tuned controllers believe in (their feed-forward, planned start,
        adaptive prior; a PD's gravity compensation), on every plant the swarm runs
        them on; default ``params``, the plant tuned for. The tuned controller carries
        it (``tune --out`` writes it as ``"model"``).
    observer : ObserverSettings or None
        The tuned controllers' observer-based feedback (:mod:`flexjoint_mj.observer`),
        held fixed while the swarm tunes; default none (the LQR kind has one anyway).

    Returns
    -------
    TuneResult
    """
    spec = get_kind(kind)
    options, model = _model_option(options, model, PAPER_PLANT if params is None else params)
    values = spec.option_values(**options)
    if "model" in values:  # a kind's model option is the controller's model
        values["model"] = model
    space = spec.search_space() if space is None else space
    if space.kind != kind:
        raise ValueError(f"space is a {space.kind!r} search space, the controller is {kind!r}")
    feedforward = check_feedforward(feedforward)
    # On the twin the swarm may evaluate a kind's faster equivalent options (IT2: the
    # exact reducer for KM, the same numbers to rounding); on MuJoCo it evaluates the
    # controller as written, so that its best cost is what MuJoCo gives the written
    # controller, to the bit.
    evaluated = spec.fast_options(**values) if plant == "twin" else values
    cost = make_objective(space, scenario, objective=objective, disturbance=disturbance,
                          delay_s=delay_s, options=evaluated,
                          feedforward=feedforward, params=params, threads=threads,
                          bounded=bounded, executor=executor, plant=plant,
                          rotor_mount=rotor_mount, integrator=integrator, sensors=sensors,
                          integral_gain=integral_gain, model=model, observer=observer)
    result = minimize(cost, space.lower, space.upper, particles=particles,
                      iterations=iterations, c1=c1, c2=c2, seed=seed, callback=callback,
                      checkpoint=checkpoint, metadata=metadata)
    point = np.array(result.x)
    vector = space.decode(point)
    controller = with_model(with_feedforward(spec.from_vector(vector, **values), feedforward),
                            model)
    if has_integral(integral_gain):
        controller = with_integral(controller, integral_gain)
    if observer is not None:
        controller = with_observer(controller, observer)
    for array in (point, vector):
        array.setflags(write=False)
    return TuneResult(kind=kind, point=point, vector=vector, controller=controller,
                      pso=result, space=space)


def objective_terms(controller: Any, scenario: Scenario | Sequence[Scenario], *,
                    objective: Objective | None = None, disturbance=None,
                    delay_s: float = 0.0, params: PlantParams | None = None,
                    threads: int | None = None, plant: str = "twin",
                    rotor_mount: str = "base", integrator: str = "auto",
                    sensors: SensorSettings | None = None) -> dict[str, Any]:
    """Return every term of a controller's cost, run whole on the chosen plant (JSON-ready).

    Parameters are those of :func:`tune_controller`; the controller carries its own
    options, feed-forward and model, so these are the figures of the controller as
    written (``params`` is the nominal plant the objective's plants are made from).

    Returns
    -------
    dict
        ``cost`` (the objective's value, rad) and per scenario: ``cost``, and per plant
        (``nominal``, ``nudge 1``, ..., ``draw 1``, ...) its ``mrse`` (rad), ``cost``
        (rad), ``total_variation`` (V per motor), ``reversals`` (per motor) and
        ``clipped`` (control periods); with draws also ``draws_median_mrse``.
    """
    objective = paper_objective() if objective is None else objective
    scenarios = _scenarios(scenario)
    nominal = PAPER_PLANT if params is None else params
    plants = objective.plants(nominal)
    labels = (["nominal"] + [f"nudge {i + 1}" for i in range(len(objective.nudges))]
              + [f"draw {i + 1}" for i in range(objective.draws)])
    batch = ControllerBatch.from_controllers([controller] * len(plants))
    terms: dict[str, Any] = {"scenarios": {}}
    per_scenario = []
    for case in scenarios:
        result = simulate_batch(batch, case, disturbance=disturbance, delay_s=delay_s,
                                params=plants, threads=threads,
                                variation_weight=objective.variation_weight,
                                reversal_band_v=objective.reversal_band_v, plant=plant,
                                rotor_mount=rotor_mount, integrator=integrator,
                                sensors=sensors)
        runs = {label: {"mrse": json_number(result.mrse[i]),
                        "cost": json_number(result.cost[i]),
                        "total_variation": [json_number(v) for v in result.total_variation[i]],
                        "reversals": [json_number(v) for v in result.reversals[i]],
                        "clipped": int(result.clipped[i])}
                for i, label in enumerate(labels)}
        value = float(objective.aggregate(np.array(result.cost)[None, :])[0])
        per_scenario.append(np.array(result.cost))
        entry = {"cost": json_number(value), "plants": runs}
        if objective.draws:
            entry["draws_median_mrse"] = json_number(
                float(np.median(result.mrse[objective.group_size:])))
        terms["scenarios"][case.name] = entry
    terms["cost"] = json_number(float(objective.cost(np.array(per_scenario)[None])[0]))
    return terms


def mujoco_mrse(controller: Any, scenario: Scenario, *, disturbance=None,
                delay_s: float = 0.0, params: PlantParams | None = None,
                rotor_mount: str = "base", integrator: str = "auto",
                feedforward_model: PlantParams | None = None,
                sensors: SensorSettings | None = None) -> float:
    """Return the MRSE of ``controller`` on :class:`~flexjoint_mj.plant.MujocoPlant`, rad.

    The per-step loop of :func:`flexjoint_mj.closed_loop.run`, independent of the
    compiled loop the swarm runs; NaN if it diverged. ``params`` is the simulated plant
    (default the paper's); the controller's feed-forward believes in its own model
    unless ``feedforward_model`` overrides it. ``sensors`` are read as the swarm read
    them (default ideal), so the two compare like with like.
    """
    from flexjoint_mj.plant import MujocoPlant

    plant = MujocoPlant(PAPER_PLANT if params is None else params, rotor_mount=rotor_mount,
                        integrator=integrator)
    trajectory = run(plant, controller, scenario, disturbance=disturbance, delay_s=delay_s,
                     feedforward_model=feedforward_model, sensors=sensors)
    return float(compute_metrics(trajectory).mrse)
