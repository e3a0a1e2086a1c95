"""The study's simulations, one function each, returning frozen result records.

Every run goes through the batched twin (:func:`flexjoint_mj.twin.simulate_batch`: the
analytic plant in closed loop, the per-step loop's exact semantics), with each
controller's own settings (an IT2 controller keeps its type reducer, a PD its gravity
compensation), on the study's nominal plant (``params``, default the paper's), so any
number here can be re-derived with ``python -m flexjoint_mj.simulate --plant analytic``
(and ``--plant-params``). The Monte-Carlo sample is cross-checked on
:class:`~flexjoint_mj.plant.MujocoPlant` per step (:func:`mujoco_crosscheck`).

No printing and no files here: the study and the report do that.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj import uncertainty
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.scenarios import Scenario, get_scenario
from flexjoint_mj.sensors import SensorSettings
from flexjoint_mj.signals import Disturbance
from flexjoint_mj.trajectory import Trajectory
from flexjoint_mj.twin import ControllerBatch, simulate_batch

__all__ = ["Runs", "MonteCarlo", "CrossCheck", "run_controllers", "preset_runs",
           "tuned_runs", "table5", "delay_runs", "delay_measures", "draw_plants", "monte_carlo",
           "disturbance_delay_grid", "mujoco_crosscheck", "PERTURBED_FIELDS", "SensorRuns",
           "sensor_runs"]

PERTURBED_FIELDS = uncertainty.STUDY_FIELDS
"""Plant constants scaled by the Monte-Carlo draws (Kb moves with Km: one constant in SI)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Runs:
    """One closed-loop set-up run for several controllers of one kind.

    Attributes
    ----------
    kind : str
        Study kind (or controller kind, for the presets).
    scenario : str
        Scenario name.
    amplitude_v : float
        Pulse disturbance amplitude, V (0: none).
    delay_s : float
        Feedback delay, s.
    mrse : ndarray, shape (n,)
        Eq. (22) per controller, rad; +inf for a failed run.
    failed : ndarray of bool, shape (n,)
        Runs stopped by divergence.
    metrics : dict of str to ndarray, or None
        :func:`flexjoint_mj.metrics.metric_arrays` per controller (recorded runs).
    trajectories : dict of int to Trajectory
        The runs kept whole (for figures and videos), by index.
    total_variation_v : ndarray, shape (n, 2), or None
        Total variation of each motor's applied voltage over the run, V (the twin's,
        recorded or not).
    reversals : ndarray, shape (n, 2), or None
        Polarity reversals of each motor's applied voltage outside a 0.5 V dead band
        (the deployable objective's count; the metrics' ``voltage_sign_changes`` use
        0.1 V).
    """

    kind: str
    scenario: str
    amplitude_v: float
    delay_s: float
    mrse: np.ndarray
    failed: np.ndarray
    metrics: Mapping[str, np.ndarray] | None
    trajectories: Mapping[int, Trajectory]
    total_variation_v: np.ndarray | None = None
    reversals: np.ndarray | None = None

    def metric(self, name: str) -> np.ndarray:
        """Return one recorded metric (``ValueError`` if the runs were not recorded)."""
        if self.metrics is None:
            raise ValueError(f"{self.kind} on {self.scenario} was not recorded: no {name!r}")
        return self.metrics[name]


def _batch(controllers: Sequence[Any]) -> ControllerBatch:
    """Return the twin batch of controllers of one kind, each keeping its own options."""
    controllers = list(controllers)
    if not controllers:
        raise ValueError("no controllers to run: give at least one")
    return ControllerBatch.from_controllers(controllers)


def run_controllers(label: str, controllers: Sequence[Any], scenario: Scenario, *,
                    amplitude_v: float = 0.0, delay_s: float = 0.0,
                    params: PlantParams | Sequence[PlantParams] | None = None,
                    record: bool = False, keep: Sequence[int] = (),
                    threads: int | None = None,
                    feedforward_model: PlantParams | None = None,
                    sensors: SensorSettings | None = None) -> Runs:
    """Run each controller once through a set-up on the twin; return the :class:`Runs`.

    Parameters
    ----------
    label : str
        Kind name for the record.
    controllers : sequence
        Controllers of one kind (fuzzy or PD), each run once.
    scenario : Scenario
        Reference, initial pose, duration.
    amplitude_v : float
        Pulse disturbance of Simulation 4 on both motors, V (0: none).
    delay_s : float
        Feedback delay, s (Simulation 5).
    params : PlantParams or sequence of PlantParams, optional
        The plant, for all runs or one per run (default the paper's).
    record : bool
        Record the series and compute every metric.
    keep : sequence of int
        Indices of runs to keep as trajectories (needs ``record``).
    threads : int, optional
        Twin worker threads.
    feedforward_model : PlantParams, optional
        An override of the model the controllers' feed-forward believes in (default
        their own, :func:`flexjoint_mj.kinds.files.controller_model`; never ``params``).
    sensors : SensorSettings, optional
        What the controllers measure (:mod:`flexjoint_mj.sensors`; one noise
        realisation, of ``sensors.noise_seed``, for the whole batch); default the
        exact state.

    Returns
    -------
    Runs
    """
    if keep and not record:
        raise ValueError("keep needs record=True: only recorded runs have trajectories")
    disturbance = Disturbance(amplitude_v) if amplitude_v != 0.0 else None
    result = simulate_batch(_batch(controllers), scenario, disturbance=disturbance,
                            delay_s=delay_s, params=params, record=record, threads=threads,
                            feedforward_model=feedforward_model, sensors=sensors)
    metrics = result.metric_arrays() if record else None
    trajectories = {int(i): result.trajectory(int(i)) for i in keep}
    return Runs(kind=label, scenario=scenario.name, amplitude_v=float(amplitude_v),
                delay_s=float(delay_s), mrse=np.array(result.mrse), failed=np.array(result.failed),
                metrics=metrics, trajectories=trajectories,
                total_variation_v=np.array(result.total_variation),
                reversals=np.array(result.reversals))


def preset_runs(scenario_name: str, readings: Sequence[str], *,
                params: PlantParams | None = None, threads: int | None = None,
                feedforward: str = "none") -> dict[str, dict[str, Runs]]:
    """Return T1 and IT2 with the paper's Table 3 presets on a scenario (Simulations 1, 2).

    Parameters
    ----------
    scenario_name : str
        ``"setpoint"`` (Simulation 1) or ``"tracking"`` (Simulation 2).
    readings : sequence of str
        Preset names of :mod:`flexjoint_mj.fuzzy.presets`.
    params : PlantParams, optional
        The plant (default the paper's).
    threads : int, optional
        Twin worker threads.
    feedforward : {"none", "flatness"}
        The presets' reference feed-forward (the paper's: none; ``--feedforward``).

    Returns
    -------
    dict
        ``{reading: {"t1": Runs, "it2": Runs}}``, recorded, the run kept (index 0).
    """
    from flexjoint_mj.fuzzy.presets import preset
    from flexjoint_mj.kinds.files import with_feedforward

    scenario = get_scenario(scenario_name)
    return {reading: {kind: run_controllers(kind, [with_feedforward(preset(reading, kind),
                                                                    feedforward)], scenario,
                                            params=params, record=True, keep=(0,),
                                            threads=threads)
                      for kind in ("t1", "it2")}
            for reading in readings}


def tuned_runs(tunings: Mapping[str, Sequence[Any]], scenario_name: str | Scenario, *,
               amplitude_v: float = 0.0, delay_s: float = 0.0, record: bool = True,
               keep: Mapping[str, int] | None = None, params: PlantParams | None = None,
               threads: int | None = None) -> dict[str, Runs]:
    """Return every tuned controller (all seeds) of every kind on one set-up.

    Parameters
    ----------
    tunings : mapping
        Kind name to its tunings (objects with ``controller``), seed order.
    scenario_name : str or Scenario
        A registered scenario's name, or the scenario itself (a scenario file's).
    amplitude_v, delay_s : float
        Disturbance amplitude (V) and feedback delay (s).
    record : bool
        Record the series and every metric.
    keep : mapping, optional
        Kind name to the index of the seed to keep as a trajectory.
    params : PlantParams, optional
        The plant (default the paper's).
    threads : int, optional
        Twin worker threads.

    Returns
    -------
    dict of str to Runs
        One entry per kind, one run per seed.
    """
    scenario = (get_scenario(scenario_name) if isinstance(scenario_name, str)
                else scenario_name)
    keep = {} if keep is None else keep
    return {name: run_controllers(name, [t.controller for t in items], scenario,
                                  amplitude_v=amplitude_v, delay_s=delay_s, record=record,
                                  keep=(keep[name],) if record and name in keep else (),
                                  params=params, threads=threads)
            for name, items in tunings.items()}


def table5(tunings: Mapping[str, Sequence[Any]], amplitudes_v: Sequence[float], *,
           params: PlantParams | None = None, threads: int | None = None,
           executor: Any = None) -> dict[str, np.ndarray]:
    """Return the set-point MRSE of every tuned seed under each pulse amplitude (Table 5).

    With an ``executor`` (:mod:`flexjoint_mj.cluster`) each amplitude is one task.

    Returns
    -------
    dict of str to ndarray
        Kind name to MRSE, shape (seeds, amplitudes), rad.
    """
    if executor is None:
        columns = [tuned_runs(tunings, "setpoint", amplitude_v=a, record=False, params=params,
                              threads=threads)
                   for a in amplitudes_v]
    else:
        threads = executor.worker_threads  # the task takes the number, not the executor
        columns = executor.map(lambda a: tuned_runs(tunings, "setpoint", amplitude_v=a,
                                                    record=False, params=params,
                                                    threads=threads),
                               list(amplitudes_v), label="table 5")
    return {name: np.stack([column[name].mrse for column in columns], axis=1)
            for name in tunings}


def delay_runs(tunings: Mapping[str, Sequence[Any]], delays_s: Sequence[float], *,
               keep: Mapping[str, int] | None = None, params: PlantParams | None = None,
               threads: int | None = None, executor: Any = None) -> dict[float, dict[str, Runs]]:
    """Return every tuned seed on the set point under each feedback delay (Simulation 5).

    With an ``executor`` (:mod:`flexjoint_mj.cluster`) each delay is one task.

    Returns
    -------
    dict
        ``{delay_s: {kind: Runs}}``, recorded, with the ``keep`` seeds as trajectories.
    """
    if executor is None:
        return {float(d): tuned_runs(tunings, "setpoint", delay_s=d, keep=keep, params=params,
                                     threads=threads)
                for d in delays_s}
    threads = executor.worker_threads  # the task takes the number, not the executor
    runs = executor.map(lambda d: tuned_runs(tunings, "setpoint", delay_s=d, keep=keep,
                                             params=params, threads=threads),
                        list(delays_s), label="simulation 5")
    return {float(d): item for d, item in zip(delays_s, runs, strict=True)}


@dataclasses.dataclass(frozen=True, eq=False)
class SensorRuns:
    """Every tuned seed of every kind on the set point, measured through each sensor level.

    Attributes
    ----------
    labels : tuple of str
        The levels, in order (the first is ``ideal``, the exact state).
    sensors : tuple of SensorSettings
        Each level's sensors (with the first realisation's noise seed).
    noise_rad : tuple of float
        Each level's link-angle noise, rad (0 without noise).
    noise_seeds : tuple of int
        The seeds of the noise realisations of every noisy level.
    mrse : dict of str to ndarray, shape (seeds, levels, realisations)
        Kind name to set-point MRSE, rad (+inf for a failed run); a level without noise
        is run once and repeated along the realisations (it has no noise to draw).
    total_variation_v : dict of str to ndarray, shape (seeds, levels, realisations, 2)
        Total variation of each motor's applied voltage, V.
    reversals : dict of str to ndarray, shape (seeds, levels, realisations, 2)
        Polarity reversals of each motor's voltage outside a 0.5 V dead band.
    """

    labels: tuple[str, ...]
    sensors: tuple[SensorSettings, ...]
    noise_rad: tuple[float, ...]
    noise_seeds: tuple[int, ...]
    mrse: Mapping[str, np.ndarray]
    total_variation_v: Mapping[str, np.ndarray]
    reversals: Mapping[str, np.ndarray]

    def kinds(self) -> tuple[str, ...]:
        """Return the kind names, in the order run."""
        return tuple(self.mrse)

    def run_count(self) -> int:
        """Return how many closed-loop runs were made (a level without noise runs once)."""
        per_seed = sum(len(self.noise_seeds) if s.noisy else 1 for s in self.sensors)
        return sum(values.shape[0] * per_seed for values in self.mrse.values())

    def seed_mrse(self, kind: str) -> np.ndarray:
        """Return each seed's MRSE at each level, the mean over the realisations, rad.

        A failed realisation makes the seed's value +inf (worse than any finite one),
        shape (seeds, levels).
        """
        values = np.asarray(self.mrse[kind], dtype=float)
        return np.mean(np.where(np.isfinite(values), values, np.inf), axis=-1)

    def seed_effort(self, kind: str) -> dict[str, np.ndarray]:
        """Return the larger motor's effort per seed and level, mean over the realisations.

        Returns
        -------
        dict of str to ndarray, shape (seeds, levels)
            ``"total_variation_v"`` (V) and ``"reversals"``.
        """
        return {"total_variation_v": np.mean(np.max(self.total_variation_v[kind], axis=-1),
                                             axis=-1),
                "reversals": np.mean(np.max(self.reversals[kind], axis=-1), axis=-1)}


def sensor_runs(tunings: Mapping[str, Sequence[Any]], levels: Sequence[SensorSettings],
                noise_seeds: Sequence[int], *, labels: Sequence[str] | None = None,
                params: PlantParams | None = None, threads: int | None = None,
                executor: Any = None) -> SensorRuns:
    """Return every tuned seed of every kind on the set point through each sensor level.

    One batch per kind, level and noise realisation: every seed of a kind (and every
    kind) sees the same noise realisation at a level, and realisation ``j`` carries the
    seed ``noise_seeds[j]`` at every level, so the levels differ in the size of the
    noise alone (:class:`~flexjoint_mj.reproduce.settings.MeasurementSettings`).

    Parameters
    ----------
    tunings : mapping
        Kind name to its tunings (objects with ``controller``), seed order.
    levels : sequence of SensorSettings
        The sensor levels, in order (normally ideal first).
    noise_seeds : sequence of int
        Seeds of the noise realisations of every noisy level (at least one).
    labels : sequence of str, optional
        Names of the levels (default each one's ``name``).
    params : PlantParams, optional
        The plant (default the paper's).
    threads : int, optional
        Twin worker threads.
    executor : executor, optional
        Where the batches go (:mod:`flexjoint_mj.cluster`), one task each; default here.

    Returns
    -------
    SensorRuns
    """
    levels = tuple(levels)
    noise_seeds = tuple(int(s) for s in noise_seeds)
    labels = tuple(s.name for s in levels) if labels is None else tuple(labels)
    if not levels or not noise_seeds or len(labels) != len(levels):
        raise ValueError(f"{len(levels)} levels, {len(labels)} labels and {len(noise_seeds)} "
                         "noise seeds: give at least one level, a label per level and a seed")
    scenario = get_scenario("setpoint")
    jobs = [(name, i, j) for name in tunings for i, level in enumerate(levels)
            for j in range(len(noise_seeds) if level.noisy else 1)]

    def run(job, threads=threads):
        name, i, j = job
        level = levels[i]
        sensors = level.with_seed(noise_seeds[j]) if level.noisy else level
        runs = run_controllers(name, [t.controller for t in tunings[name]], scenario,
                               params=params, threads=threads, sensors=sensors)
        return runs.mrse, runs.total_variation_v, runs.reversals

    if executor is None:
        values = [run(job) for job in jobs]
    else:
        workers = executor.worker_threads  # the task takes the number, not the executor
        values = executor.map(lambda job: run(job, workers), jobs, label="measurement")
    shape = (len(levels), len(noise_seeds))
    mrse, variation, reversals = {}, {}, {}
    for name, items in tunings.items():
        seeds = len(items)
        mrse[name] = np.empty((seeds, *shape))
        variation[name] = np.empty((seeds, *shape, 2))
        reversals[name] = np.empty((seeds, *shape, 2))
    for (name, i, j), (m, v, r) in zip(jobs, values, strict=True):
        # A level without noise ran once: every realisation is that run.
        columns = slice(j, j + 1) if levels[i].noisy else slice(None)
        mrse[name][:, i, columns] = m[:, None]
        variation[name][:, i, columns] = v[:, None]
        reversals[name][:, i, columns] = r[:, None]
    for arrays in (mrse, variation, reversals):
        for array in arrays.values():
            array.setflags(write=False)
    return SensorRuns(labels=labels, sensors=levels,
                      noise_rad=tuple(float(s.link_noise_rad) for s in levels),
                      noise_seeds=noise_seeds, mrse=mrse, total_variation_v=variation,
                      reversals=reversals)


def delay_measures(sim5: Mapping[float, Mapping[str, Runs]], delays_s: Sequence[float],
                   kinds: Sequence[str] = ("t1", "it2")) -> tuple[dict, dict]:
    """Return the measures of Simulation 5's claim per kind, shape (seeds, delays).

    Parameters
    ----------
    sim5 : mapping
        ``{delay_s: {kind: Runs}}`` of :func:`delay_runs` (recorded).
    delays_s : sequence of float
        The delays, in the order of the columns.
    kinds : sequence of str
        The kinds to return.

    Returns
    -------
    overshoot_pct : dict of str to ndarray
        The largest overshoot over the joints, % of the step.
    oscillation : dict of str to ndarray
        Velocity-error sign changes summed over the joints.
    """
    def across(pick):
        return {k: np.stack([pick(sim5[d][k]) for d in delays_s], axis=1) for k in kinds}

    # np.max and np.sum keep a failed run's NaN, which the comparison reads as worst.
    return (across(lambda runs: np.max(runs.metric("overshoot"), axis=-1)),
            across(lambda runs: np.sum(runs.metric("oscillation"), axis=-1)))


@dataclasses.dataclass(frozen=True, eq=False)
class MonteCarlo:
    """Plants with parameter error and every tuned seed's set-point MRSE on them.

    Attributes
    ----------
    factors : ndarray, shape (draws, fields, 2)
        Scale factor of each perturbed constant (:data:`PERTURBED_FIELDS` unless
        :func:`monte_carlo` was given others) per joint.
    plants : tuple of PlantParams
        The drawn plants.
    mrse : dict of str to ndarray, shape (seeds, draws)
        Kind name to each seed's MRSE on each plant, rad (+inf for a failed run).
    nominal : dict of str to ndarray, shape (seeds,)
        Kind name to each seed's MRSE on the nominal plant, rad.
    """

    factors: np.ndarray
    plants: tuple[PlantParams, ...]
    mrse: Mapping[str, np.ndarray]
    nominal: Mapping[str, np.ndarray]


def draw_plants(draws: int, spread: float, seed: int,
                base: PlantParams = PAPER_PLANT) -> tuple[np.ndarray, tuple[PlantParams, ...]]:
    """Return plants whose m, K, R and Km (with Kb) are scaled by uniform random factors.

    :func:`flexjoint_mj.uncertainty.draw_plants` of :data:`PERTURBED_FIELDS`.

    Parameters
    ----------
    draws : int
        Number of plants.
    spread : float
        Factors are uniform in ``[1 - spread, 1 + spread]``, independent per constant and
        joint (``Kb`` takes ``Km``'s factor: Km = Kb in SI, docs/paper-corrections.md).
    seed : int
        Seed of the ``numpy.random.Generator``.
    base : PlantParams
        The nominal plant.

    Returns
    -------
    factors : ndarray, shape (draws, 4, 2)
        Factor of each of :data:`PERTURBED_FIELDS` (rows) per joint (columns).
    plants : tuple of PlantParams
    """
    return uncertainty.draw_plants(draws, spread, seed, base, PERTURBED_FIELDS)


def monte_carlo(tunings: Mapping[str, Sequence[Any]], draws: int, spread: float, seed: int, *,
                fields: Sequence[str] = PERTURBED_FIELDS, base: PlantParams = PAPER_PLANT,
                threads: int | None = None, executor: Any = None) -> MonteCarlo:
    """Return every tuned seed of every kind on the same randomly perturbed plants.

    A controller with reference feed-forward keeps computing it from ``base`` on every
    draw: the error is in the plant, not in what the controller believes.

    Parameters
    ----------
    tunings : mapping
        Kind name to its tunings (objects with ``controller``), seed order.
    draws, spread, seed
        As :func:`draw_plants`.
    fields : sequence of str
        The constants the draws scale (default :data:`PERTURBED_FIELDS`;
        :data:`flexjoint_mj.uncertainty.ALL_BUT_GEOMETRY` for every constant but the
        lengths and gear ratios).
    base : PlantParams
        The nominal plant the draws scale (and a feed-forward believes in).
    threads : int, optional
        Twin worker threads.
    executor : executor, optional
        Where the runs go (:mod:`flexjoint_mj.cluster`): each kind's seed x plant runs
        in chunks of runs, its nominal runs as one more task; default here.

    Returns
    -------
    MonteCarlo
    """
    factors, plants = uncertainty.draw_plants(draws, spread, seed, base, fields)
    scenario = get_scenario("setpoint")
    mrse, nominal = {}, {}
    if executor is not None:
        mrse, nominal = _farmed_monte_carlo(tunings, plants, scenario, executor, base)
    for name, items in ({} if executor is not None else tunings).items():
        controllers = [t.controller for t in items]
        # Seed-major: run s * draws + d is seed s on plant d.
        runs = run_controllers(name, [c for c in controllers for _ in plants], scenario,
                               params=plants * len(controllers), threads=threads,
                               feedforward_model=base)
        mrse[name] = runs.mrse.reshape(len(controllers), draws)
        nominal[name] = run_controllers(name, controllers, scenario, params=base,
                                        threads=threads).mrse
    factors.setflags(write=False)
    return MonteCarlo(factors=factors, plants=plants, mrse=mrse, nominal=nominal)


def disturbance_delay_grid(tunings: Mapping[str, Sequence[Any]], amplitudes_v: Sequence[float],
                           delays_s: Sequence[float], *, params: PlantParams | None = None,
                           threads: int | None = None,
                           executor: Any = None) -> dict[str, np.ndarray]:
    """Return every tuned seed's set-point MRSE over pulse amplitude x feedback delay.

    With an ``executor`` (:mod:`flexjoint_mj.cluster`) each cell is one task.

    Returns
    -------
    dict of str to ndarray
        Kind name to MRSE, shape (seeds, amplitudes, delays), rad (+inf where a run
        failed).
    """
    scenario = get_scenario("setpoint")
    grid = {}
    if executor is not None:
        # One task per cell: every kind's seeds under one amplitude and delay.
        cells = [(name, amplitude, delay) for name in tunings for amplitude in amplitudes_v
                 for delay in delays_s]
        threads = executor.worker_threads  # the task takes the number, not the executor
        values = executor.map(lambda cell: run_controllers(
            cell[0], [t.controller for t in tunings[cell[0]]], scenario, amplitude_v=cell[1],
            delay_s=cell[2], params=params, threads=threads).mrse, cells, label="grid")
        shape = (len(amplitudes_v), len(delays_s))
        for index, name in enumerate(tunings):
            block = values[index * shape[0] * shape[1]:(index + 1) * shape[0] * shape[1]]
            grid[name] = np.stack(block, axis=1).reshape(len(block[0]), *shape)
        return grid
    for name, items in tunings.items():
        controllers = [t.controller for t in items]
        cells = np.empty((len(controllers), len(amplitudes_v), len(delays_s)))
        for i, amplitude in enumerate(amplitudes_v):
            for j, delay in enumerate(delays_s):
                cells[:, i, j] = run_controllers(name, controllers, scenario,
                                                 amplitude_v=amplitude, delay_s=delay,
                                                 params=params, threads=threads).mrse
        grid[name] = cells
    return grid


def _farmed_monte_carlo(tunings: Mapping[str, Sequence[Any]], plants: tuple, scenario: Scenario,
                        executor: Any, base: PlantParams) -> tuple[dict, dict]:
    """The runs of :func:`monte_carlo` on an executor: chunks of runs, then the nominal ones."""
    from flexjoint_mj.cluster import row_chunks

    jobs, sizes = [], {}
    for name, items in tunings.items():
        controllers = [t.controller for t in items]
        # Seed-major, as in-process: run s * draws + d is seed s on plant d.
        runs = [c for c in controllers for _ in plants]
        params = list(plants) * len(controllers)
        chunks = row_chunks(len(runs), executor.chunk_count(len(runs)))
        jobs += [(name, runs[part], params[part]) for part in chunks]
        jobs.append((name, controllers, base))
        sizes[name] = len(chunks)
    threads = executor.worker_threads  # the task takes the number, not the executor
    values = executor.map(lambda job: run_controllers(
        job[0], job[1], scenario, params=job[2], threads=threads,
        feedforward_model=base).mrse, jobs, label="monte carlo")
    mrse, nominal, start = {}, {}, 0
    for name, items in tunings.items():
        parts = values[start:start + sizes[name]]
        mrse[name] = np.concatenate(parts).reshape(len(items), len(plants))
        nominal[name] = values[start + sizes[name]]
        start += sizes[name] + 1
    return mrse, nominal


@dataclasses.dataclass(frozen=True)
class CrossCheck:
    """One Monte-Carlo plant run on both the twin and MuJoCo.

    Attributes
    ----------
    kind : str
        Kind name.
    draw : int
        Index of the Monte-Carlo plant.
    twin_mrse, mujoco_mrse : float
        MRSE on the twin and on ``MujocoPlant(params)`` per step, rad.
    relative_gap : float
        ``|mujoco / twin - 1|``.
    """

    kind: str
    draw: int
    twin_mrse: float
    mujoco_mrse: float
    relative_gap: float


def mujoco_crosscheck(best: Mapping[str, tuple[int, Any]], sample: MonteCarlo,
                      draws: int, *, nominal: PlantParams = PAPER_PLANT) -> list[CrossCheck]:
    """Re-run the first ``draws`` Monte-Carlo plants of each kind's best seed on MuJoCo.

    Parameters
    ----------
    best : mapping
        Kind name to ``(seed index, tuning)`` of its best seed.
    sample : MonteCarlo
        The twin's runs on the drawn plants.
    draws : int
        How many plants, from the first.
    nominal : PlantParams
        The plant the draws scale, which a feed-forward believes in.

    Returns
    -------
    list of CrossCheck
        Per step on ``MujocoPlant(params)`` with :func:`flexjoint_mj.closed_loop.run`.
    """
    from flexjoint_mj.tuning import mujoco_mrse

    scenario = get_scenario("setpoint")
    checks = []
    for name, (index, tuning) in best.items():
        for draw in range(draws):
            twin = float(sample.mrse[name][index, draw])
            mujoco = mujoco_mrse(tuning.controller, scenario, params=sample.plants[draw],
                                 feedforward_model=nominal)
            gap = abs(mujoco / twin - 1.0) if math.isfinite(twin) and twin > 0 else math.nan
            checks.append(CrossCheck(name, draw, twin, mujoco, gap))
    return checks


@dataclasses.dataclass(frozen=True)
class ScenarioCheck:
    """One tuned seed on one scenario, nominal plant, run on both the twin and MuJoCo.

    Attributes
    ----------
    kind : str
        Kind name.
    seed_index : int
        Index of the seed in the kind's tunings.
    scenario : str
        Scenario name.
    twin_mrse, mujoco_mrse : float
        MRSE on the twin (the study's number) and per step on ``MujocoPlant``, rad.
    relative_gap : float
        ``|mujoco / twin - 1|``.
    """

    kind: str
    seed_index: int
    scenario: str
    twin_mrse: float
    mujoco_mrse: float
    relative_gap: float


def scenario_crosscheck(tunings: Mapping[str, Sequence[Any]],
                        sim3: Mapping[str, Mapping[str, Runs]], *,
                        params: PlantParams | None = None,
                        scenarios: Mapping[str, Scenario] | None = None
                        ) -> list[ScenarioCheck]:
    """Re-run every tuned seed of Simulation 3 on MuJoCo, scenario by scenario.

    The Monte-Carlo cross-check covers the set point only; the tracking scenario
    holds the links still between moves, where the stiff friction makes a fixed-step
    closed loop sensitive to rounding, so every number of Simulation 3 is checked
    against the per-step MuJoCo loop here.

    Parameters
    ----------
    tunings : mapping
        Kind name to its tunings (objects with ``controller``), seed order.
    sim3 : mapping
        ``{scenario: {kind: Runs}}`` of :func:`tuned_runs`, one run per seed.
    params : PlantParams, optional
        The nominal plant (default the paper's).
    scenarios : mapping, optional
        Scenarios of ``sim3`` by name that are not registered ones (a scenario file's);
        the others are looked up by name.

    Returns
    -------
    list of ScenarioCheck
    """
    from flexjoint_mj.tuning import mujoco_mrse

    scenarios = {} if scenarios is None else scenarios
    checks = []
    for scenario_name, by_kind in sim3.items():
        scenario = scenarios.get(scenario_name) or get_scenario(scenario_name)
        for name, runs in by_kind.items():
            for index, tuning in enumerate(tunings[name]):
                twin = float(runs.mrse[index])
                mujoco = mujoco_mrse(tuning.controller, scenario, params=params)
                gap = (abs(mujoco / twin - 1.0) if math.isfinite(twin) and twin > 0
                       else math.nan)
                checks.append(ScenarioCheck(name, index, scenario_name, twin, mujoco, gap))
    return checks
