"""Public entry of the twin: :func:`simulate_batch` and its :class:`BatchResult`."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import numbers
from collections.abc import Iterator, Sequence
from typing import Any

import numba
import numpy as np

from flexjoint_mj.closed_loop import DIVERGENCE_NORM
from flexjoint_mj.metrics import MetricSettings, metric_arrays
from flexjoint_mj.params import PlantParams
from flexjoint_mj.scenarios import Scenario
from flexjoint_mj.sensors import SensorSettings, filter_coefficient
from flexjoint_mj.trajectory import Trajectory
from flexjoint_mj.twin import advance as adv
from flexjoint_mj.twin import loop_kernels, plant_kernels
from flexjoint_mj.twin.controllers import ControllerBatch
from flexjoint_mj.twin.law import checked_law
from flexjoint_mj.twin.problem import DEFAULT_TIMESTEP_S, PLANT_MODELS, Problem, prepare
from flexjoint_mj.twin.reference import run_reference

__all__ = ["simulate_batch", "BatchResult", "BACKENDS", "PLANT_MODELS"]

BACKENDS = ("compiled", "numpy")


@dataclasses.dataclass(frozen=True, eq=False)
class BatchResult:
    """Outcome of B closed loops; arrays keep the controllers' leading shape ``S``.

    Attributes
    ----------
    mrse : ndarray, shape S
        Eq. (22) per run, rad; ``+inf`` for a failed run (the PSO cost as it is).
    cost : ndarray, shape S
        ``(sum_k sqrt(e1² + e2²) + w sum_k (|Δu1| + |Δu2|)) / (N + 1)``, rad, with the
        batch's ``variation_weight`` w (rad/V): the MRSE plus the weighted total
        variation of the applied voltages; equal to ``mrse`` for ``w = 0``.
    total_variation : ndarray, shape S + (2,)
        Per motor, ``sum_k |u_k - u_k-1|`` of the applied voltage over the run, V.
    reversals : ndarray, shape S + (2,)
        Per motor, sign changes of the applied voltage with the batch's dead band.
    clipped : ndarray, shape S
        Control periods in which the plant's limit clipped controller plus
        feed-forward plus disturbance.
    failed : ndarray of bool, shape S
        The run stopped on a non-finite state or one whose norm exceeded the
        divergence bound.
    failure_time_s : ndarray, shape S
        Sample time of the first failed state, s; NaN for runs that did not fail.
    capped : ndarray of bool, shape S
        The run stopped because its cost was certain to exceed its ``cost_caps``
        entry; its ``cost`` (and ``mrse``, and the voltage figures) are then lower
        bounds, the cost strictly above the cap.
    evaluations : ndarray, shape S
        Evaluations of the plant's right-hand side in the run (one ``mj_forward`` each
        on MuJoCo): the integration's work.
    time_s : ndarray, shape (N + 1,)
        Sample times, s.
    q_ref, dq_ref : ndarray, shape (N + 1, 2)
        Reference, rad and rad/s.
    state : ndarray, shape S + (N + 1, 10), or None
        Plant states (``record=True`` only); NaN after a failure.
    voltage : ndarray, shape S + (N + 1, 2), or None
        Voltage applied over each period (after disturbance and the plant's
        clip), V; last row repeated, as in :class:`~flexjoint_mj.trajectory.Trajectory`.
    controller_voltage : ndarray, shape S + (N + 1, 2), or None
        The controller's voltage before the disturbance, V.
    scenario : str
        Scenario name.
    meta : dict
        JSON-ready settings of the batch (``sensors``: the sensor settings).
    sensed : ndarray, shape S + (N + 1, 6), or None
        What the sensors read at each sample before the delay line, ``[q1, q2, qm1,
        qm2, dq1, dq2]`` (rad, rad/s), as :attr:`Trajectory.sensed
        <flexjoint_mj.trajectory.Trajectory>`; None with ideal sensors or without
        ``record=True``.
    """

    mrse: np.ndarray
    cost: np.ndarray
    total_variation: np.ndarray
    reversals: np.ndarray
    clipped: np.ndarray
    failed: np.ndarray
    failure_time_s: np.ndarray
    capped: np.ndarray
    evaluations: np.ndarray
    time_s: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    state: np.ndarray | None
    voltage: np.ndarray | None
    controller_voltage: np.ndarray | None
    scenario: str
    meta: dict
    sensed: np.ndarray | None = None

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def recorded(self) -> bool:
        """Whether the time series were recorded."""
        return self.state is not None

    @property
    def error(self) -> np.ndarray:
        """Tracking errors ``q_ref - q``, shape S + (N + 1, 2), rad (needs ``record=True``)."""
        return self.q_ref - self._series("state")[..., 0:2]

    def metric_arrays(self, settings: MetricSettings | None = None) -> dict[str, np.ndarray]:
        """Return every metric of :func:`flexjoint_mj.metrics.metric_arrays` per run.

        Parameters
        ----------
        settings : MetricSettings, optional
            Thresholds of the metrics.

        Returns
        -------
        dict of str to ndarray
            Each metric with the leading shape S (per-joint metrics add an axis of 2).
            Failed runs give NaN, as the per-step path's records do.
        """
        state = self._series("state")
        return metric_arrays(self.time_s, self.q_ref, self.dq_ref, state[..., 0:2],
                             state[..., 4:6], self._series("voltage"), settings)

    def trajectory(self, index: int | tuple[int, ...]) -> Trajectory:
        """Return run ``index`` as a :class:`~flexjoint_mj.trajectory.Trajectory`.

        The measured signals are what the sensors read (the recorded states with ideal
        sensors) delayed by the batch's delay, as the per-step loop records them;
        ``fuzzy_inputs`` is None. Needs ``record=True``.
        """
        state = self._series("state")[index]
        if state.ndim != 2:
            raise ValueError(
                f"index {index!r} does not select one run of a batch of shape "
                f"{self.mrse.shape}"
            )
        if bool(self.capped[index]):
            raise ValueError(
                f"run {index!r} was stopped at its cost cap; run it without cost_caps to "
                "record it whole"
            )
        delay = self.meta["delay_steps"]
        rows = np.maximum(np.arange(state.shape[0]) - delay, 0)
        sensed = None if self.sensed is None else self.sensed[index]
        read = state[:, [0, 1, 4, 5]] if sensed is None else sensed[:, [0, 1, 4, 5]]
        measured = read[rows]
        failed = bool(self.failed[index])
        # A numpy integer (an argsort's element) is one index, like an int.
        single = isinstance(index, numbers.Integral)
        meta = dict(self.meta, run_index=int(index) if single else [int(i) for i in index],
                    stop_time_s=float(self.failure_time_s[index]) if failed else None)
        return Trajectory(time_s=self.time_s, q_ref=self.q_ref, dq_ref=self.dq_ref,
                          state=state, measured=measured, voltage=self.voltage[index],
                          controller_voltage=self.controller_voltage[index],
                          fuzzy_inputs=None, scenario=self.scenario, meta=meta,
                          diverged=failed, sensed=sensed)

    def _series(self, name: str) -> np.ndarray:
        value = getattr(self, name)
        if value is None:
            raise ValueError(f"{name} was not recorded: run simulate_batch(..., record=True)")
        return value


def simulate_batch(controllers: ControllerBatch, scenario: Scenario, *, disturbance=None,
                   delay_s: float = 0.0,
                   params: PlantParams | Sequence[PlantParams] | None = None,
                   record: bool = False, threads: int | None = None,
                   timestep_s: float = DEFAULT_TIMESTEP_S,
                   divergence_bound: float = DIVERGENCE_NORM,
                   cost_caps=None, variation_weight: float = 0.0,
                   reversal_band_v: float = 0.5,
                   feedforward_model: PlantParams | None = None,
                   backend: str = "compiled", plant: str = "twin",
                   rotor_mount: str = "base", integrator: str = "auto",
                   sensors: SensorSettings | None = None) -> BatchResult:
    """Run B independent closed loops of controller and plant; return their outcome.

    Each run is the closed loop of :func:`flexjoint_mj.closed_loop.run` with an
    :class:`~flexjoint_mj.plant.AnalyticPlant` (``plant="twin"``) or a
    :class:`~flexjoint_mj.plant.MujocoPlant` (``plant="mujoco"``) of the same
    integrator, the voltage held over each control period: same sample times, delay
    line, feed-forward and disturbance placement and divergence test, so the MRSE
    agrees with that path to rounding. Both plants run in the same compiled loop; on
    MuJoCo every worker thread has its own ``mjData`` and every distinct plant its
    own ``mjModel`` (:mod:`flexjoint_mj.plant.engine`).

    Parameters
    ----------
    controllers : ControllerBatch
        Kind, parameter vectors ``(S..., dims)`` and shared settings.
    scenario : Scenario
        Reference, initial angles, duration and control period.
    disturbance : Disturbance, optional
        Voltage added to each controller's output (``voltage(t) -> (..., 2)``, V);
        the plant's limit then applies to the sum.
    delay_s : float
        Transport delay of the measurement, s: a whole number of control periods,
        shorter than the run. Default 0.
    params : PlantParams or sequence of PlantParams, optional
        The simulated plant: one for every run, or one per run (B of them, in the
        order of ``controllers.rows()``). Default the paper's plant.
    record : bool
        Keep the state and voltage series (memory: 112 bytes per run and sample).
    threads : int, optional
        Worker threads of the compiled back end (1 .. numba's thread count);
        default all of them.
    timestep_s : float
        The RK4 step (``integrator="rk4"``), s; must divide the control period.
        Default 0.5 ms. The adaptive scheme chooses its own steps.
    divergence_bound : float
        A state whose Euclidean norm exceeds this has diverged (default that of
        :mod:`flexjoint_mj.closed_loop`).
    cost_caps : array_like, optional
        Compiled back end only: per run (broadcast to the controllers' shape S), a
        cost in rad above which the exact value is not needed. The running sum of the
        cost only grows, so once it passes ``cap·(N + 1)·(1 + 1e-12)`` the run
        stops, is flagged ``capped`` and reports the lower bound reached, which is
        above the cap; ``inf`` never caps. A swarm passes each particle's personal
        best: a capped particle could not have improved it, so the swarm moves
        exactly as with full runs, for a fraction of the work. A kind without a
        compiled law runs every loop to the end whatever the caps (none is capped).
    variation_weight : float
        ``w`` of :attr:`BatchResult.cost`, rad/V (>= 0). Default 0: the cost is the MRSE.
    reversal_band_v : float
        Dead band of :attr:`BatchResult.reversals`, V (> 0; default 0.5).
    feedforward_model : PlantParams, optional
        An explicit override of the model the controllers' feed-forward, planned start
        and adaptive prior believe in (``controllers.feedforward``); default their own,
        ``controllers.model`` (the paper's plant unless set), never ``params``: the
        error is in the plant, not in what the controllers believe.
    backend : {"compiled", "numpy"}
        The numba kernels, or the readable numpy path they are tested against (the
        twin only). A kind without a compiled law (a plug-in's, say) always runs the
        numpy path on the twin, and cannot run a MuJoCo batch.
    plant : {"twin", "mujoco"}
        The reduced model compiled, or MuJoCo's mechanics with the motor-electrics
        layer (:class:`~flexjoint_mj.plant.MujocoPlant`'s kernels).
    rotor_mount : {"base", "link"}
        Where rotor 2 sits; ``"link"`` (on link 1) is a MuJoCo model only.
    integrator : {"auto", "ark", "rk4"}
        The adaptive IMEX scheme of :mod:`flexjoint_mj.integration`, fixed-step RK4,
        or (default) the adaptive one unless a plant has ``coulomb_eps = 0``.
    sensors : SensorSettings, optional
        What the controllers measure (:mod:`flexjoint_mj.sensors`): quantised angles,
        an estimated link speed, noise, read before the delay line exactly as
        :func:`flexjoint_mj.closed_loop.run` reads them (the same numbers to the bit).
        One noise realisation, from ``sensors.noise_seed``, serves every run of the
        batch, as one per-step run with that seed sees it. Default (None) or ideal: the
        exact state, the loop as without sensors.

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        On any invalid argument.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}: use one of {', '.join(BACKENDS)}")
    problem = prepare(controllers, scenario, disturbance=disturbance, delay_s=delay_s,
                      params=params, timestep_s=timestep_s, divergence_bound=divergence_bound,
                      variation_weight=variation_weight, reversal_band_v=reversal_band_v,
                      feedforward_model=feedforward_model, plant=plant,
                      rotor_mount=rotor_mount, integrator=integrator, sensors=sensors)
    sum_caps = _sum_caps(cost_caps, problem)
    if problem.plant == "mujoco" and (backend == "numpy" or problem.law.compiled is None):
        reason = ("the numpy back end runs the twin only" if backend == "numpy" else
                  f"controller kind {controllers.kind!r} has no compiled law")
        raise ValueError(
            f"plant='mujoco' runs the compiled loop, but {reason}; run "
            "flexjoint_mj.closed_loop.run on a MujocoPlant per controller instead")
    if problem.law.compiled is None:
        # The numpy path is the only one for this kind. Caps only save time, and a swarm
        # moves the same with full runs, so the caller's caps are not an error here.
        backend, cost_caps = "numpy", None
    if backend == "compiled":
        checked_law(problem.law.compiled, controllers.kind)
        with _thread_count(threads):
            records = _run_compiled(problem, bool(record), sum_caps)
    else:
        if cost_caps is not None:
            raise ValueError(
                "cost_caps is a speed option of the compiled back end; the numpy reference "
                "always runs every loop to the end"
            )
        _thread_count_value(threads)
        records = run_reference(problem)
    return _result(problem, records, bool(record), backend)


# Margin on a cap so that rounding of the final division cannot turn a capped run
# into one whose full cost would have been at or below the cap.
_CAP_MARGIN = 1e-12


def _sum_caps(cost_caps, problem: Problem) -> np.ndarray:
    runs = problem.runs
    if cost_caps is None:
        return np.full(runs, np.inf)
    caps = np.asarray(cost_caps, dtype=float)
    try:
        caps = np.broadcast_to(caps, problem.controllers.shape).reshape(runs)
    except ValueError:
        raise ValueError(
            f"cost_caps has shape {caps.shape}: it must broadcast to the controllers' "
            f"shape {problem.controllers.shape}"
        ) from None
    if np.any(np.isnan(caps)) or np.any(caps < 0.0):
        raise ValueError("cost_caps must be >= 0 rad or inf (no cap), never NaN")
    return np.ascontiguousarray(caps * ((problem.steps + 1) * (1.0 + _CAP_MARGIN)))


def _run_compiled(problem: Problem, record: bool, sum_caps: np.ndarray
                  ) -> dict[str, np.ndarray]:
    runs, samples = problem.runs, problem.steps + 1
    law = problem.law
    out = np.empty((runs, loop_kernels.N_OUT))
    flags = np.empty((runs, loop_kernels.N_FLAGS), dtype=np.int64)
    shape = (runs, samples) if record else (0, 0)
    state = np.empty(shape + (10,))
    voltage = np.empty(shape + (2,))
    control = np.empty(shape + (2,))
    sensors = problem.sensors
    sensing = not sensors.ideal
    sensed = np.empty(((runs, samples) if record and sensing else (0, 0)) + (6,))
    # The kernel's signature takes writable arrays (numba types read-only ones apart);
    # the problem's are read-only, so the kernel gets copies.
    inputs = (np.array(a) for a in (
        law.ints, law.floats, problem.controllers.joint_rows(),
        problem.controllers.integral_rows(), problem.plant_rows,
        problem.x0, problem.q_ref, problem.dq_ref, problem.added_v, problem.kind_input_v,
        problem.noise_rad if sensing else np.zeros((0, 4))))
    advance, handles, models, plant_work, keep = _plant_advance(problem)
    counts = np.zeros(loop_kernels.N_COUNTS, dtype=np.int64)
    counts[loop_kernels.C_DELAY] = problem.delay_steps
    counts[loop_kernels.C_WORK_ROWS], counts[loop_kernels.C_WORK_COLS] = law.work_shape
    counts[loop_kernels.C_STATE] = law.state_size
    counts[loop_kernels.C_PLANT_ROWS], counts[loop_kernels.C_PLANT_COLS] = plant_work
    settings = np.zeros(loop_kernels.N_SETTINGS)
    settings[adv.S_STEP] = problem.timestep_s
    settings[adv.S_PERIOD] = problem.scenario.control_period_s
    settings[loop_kernels.S_CONTROL_LIMIT] = problem.controllers.voltage_limit
    settings[loop_kernels.S_BOUND] = problem.divergence_bound
    settings[loop_kernels.S_TV_WEIGHT] = problem.variation_weight
    settings[loop_kernels.S_REVERSAL_BAND] = problem.reversal_band_v
    if sensing:
        _sensor_settings(sensors, problem.scenario.control_period_s, counts, settings)
    if problem.adaptive:
        counts[loop_kernels.C_ADAPTIVE] = 1
        loop_kernels.write_adaptive_settings(problem.feedforward_model,
                                             problem.scenario.control_period_s, settings)
    if problem.observer is not None:
        design = problem.observer
        counts[loop_kernels.C_OBSERVER] = 1
        counts[loop_kernels.C_OBSERVER_DELAY] = design.delay_steps
        settings[loop_kernels.S_OBSERVER_LIMIT] = problem.feedforward_model.voltage_limit
        observer = np.hstack([design.transition, design.input, design.gain])
        planned, feedback = np.array(problem.planned), np.array(problem.feedback)
    else:
        observer, planned, feedback = np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((runs, 1, 1))
    loop_kernels.kernel()(law.compiled, advance, law.mode, *inputs, handles, models, counts,
                          settings, sum_caps, observer, planned, feedback, record, out, flags,
                          state, voltage, control, sensed)
    del keep  # the MuJoCo models and data behind the handles may go from here on
    records = {"mrse": out[:, loop_kernels.O_MRSE], "cost": out[:, loop_kernels.O_COST],
               "evaluations": out[:, loop_kernels.O_EVALUATIONS],
               "total_variation": out[:, loop_kernels.O_TV1:loop_kernels.O_TV2 + 1],
               "reversals": out[:, loop_kernels.O_REV1:loop_kernels.O_REV2 + 1],
               "clipped": out[:, loop_kernels.O_CLIPPED],
               "failed_at": flags[:, loop_kernels.F_FAILED_AT],
               "capped_at": flags[:, loop_kernels.F_CAPPED_AT]}
    if record:
        records.update(state=state, voltage=voltage, controller_voltage=control)
        if sensing:
            records["sensed"] = sensed
    return records


def _sensor_settings(sensors: SensorSettings, period_s: float, counts: np.ndarray,
                     settings: np.ndarray) -> None:
    """Write the sensors into the kernel's ``counts`` and ``settings`` (``C_*``, ``S_*``)."""
    counts[loop_kernels.C_SENSORS] = 1
    # Δ and α exactly as flexjoint_mj.sensors computes them (quantise, SensorReader).
    for flag, step, per_rev in (
            (loop_kernels.C_LINK_COUNTS, loop_kernels.S_LINK_STEP, sensors.link_counts_per_rev),
            (loop_kernels.C_MOTOR_COUNTS, loop_kernels.S_MOTOR_STEP,
             sensors.motor_counts_per_rev)):
        if per_rev is not None:
            counts[flag] = 1
            settings[step] = 2.0 * math.pi / per_rev
    if sensors.speed_cutoff_hz is not None:
        counts[loop_kernels.C_SPEED_FILTER] = 1
        settings[loop_kernels.S_ALPHA] = filter_coefficient(sensors.speed_cutoff_hz,
                                                             float(period_s))


# The compiled advance of each integrator, by name in the plant's kernel module
# (twin/plant_kernels.py for the twin, plant/stage_kernels.py for MuJoCo).
_ADVANCES = {"ark": "ark_advance", "rk4": "rk4_advance"}


def _plant_advance(problem: Problem):
    """The plant's compiled advance, its handles, each run's model, the scratch shape."""
    threads = numba.get_num_threads()
    if problem.plant == "twin":
        function = getattr(plant_kernels, _ADVANCES[problem.integrator])
        function.compile(adv.ADVANCE_SIGNATURE)
        handles = np.zeros((threads, 1, 0), dtype=np.intp)
        return function, handles, np.zeros(problem.runs, dtype=np.int64), (1, 1), None
    from flexjoint_mj.plant import engine, stage_kernels

    function = getattr(stage_kernels, _ADVANCES[problem.integrator])
    function.compile(adv.ADVANCE_SIGNATURE)
    handles, models, keep = engine.MODEL_BANK.handles(problem.plants, problem.rotor_mount,
                                                      threads)
    nv = int(handles[0, 0, stage_kernels.H_NV])
    return function, handles, models, stage_kernels.work_shape(nv), keep


def _result(problem: Problem, records: dict[str, np.ndarray], record: bool,
            backend: str) -> BatchResult:
    shape = problem.controllers.shape
    failed_at = records["failed_at"]
    failed = failed_at >= 0
    failure_time = np.where(failed, problem.time_s[np.maximum(failed_at, 0)], np.nan)
    series = {}
    for name in ("state", "voltage", "controller_voltage", "sensed"):
        array = records.get(name) if record else None
        series[name] = None if array is None else array.reshape(shape + array.shape[1:])
    batch = problem.controllers
    disturbance = problem.disturbance
    meta = {
        "backend": backend,
        "controller": batch.kind,
        "options": batch.json_options(),
        "feedforward": batch.feedforward,
        "integral_gains": batch.integral_rows().tolist(),
        "observer": None if batch.observer is None else batch.observer.to_dict(),
        "variation_weight": problem.variation_weight,
        "reversal_band_v": problem.reversal_band_v,
        "runs": problem.runs,
        "duration_s": problem.scenario.duration_s,
        "control_period_s": problem.scenario.control_period_s,
        "timestep_s": problem.timestep_s,
        "samples": problem.steps + 1,
        "delay_s": problem.delay_s,
        "delay_steps": problem.delay_steps,
        "disturbance": disturbance.to_dict() if hasattr(disturbance, "to_dict") else None,
        "divergence_bound": problem.divergence_bound,
        "plant": problem.plant,
        "rotor_mount": problem.rotor_mount,
        "integrator": problem.integrator,
        "sensors": problem.sensors.to_dict(),
    }
    capped = records.get("capped_at", np.full(problem.runs, -1)) >= 0
    return BatchResult(
        mrse=records["mrse"].reshape(shape), cost=records["cost"].reshape(shape),
        total_variation=records["total_variation"].reshape(shape + (2,)),
        reversals=records["reversals"].reshape(shape + (2,)),
        clipped=records["clipped"].reshape(shape), failed=failed.reshape(shape),
        failure_time_s=failure_time.reshape(shape), capped=capped.reshape(shape),
        evaluations=np.asarray(records["evaluations"], dtype=float).reshape(shape),
        time_s=problem.time_s.copy(),
        q_ref=problem.q_ref.copy(), dq_ref=problem.dq_ref.copy(), scenario=problem.scenario.name,
        meta=meta, **series)


def _thread_count_value(threads: Any) -> int:
    available = numba.config.NUMBA_NUM_THREADS
    if threads is None:
        return available
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) \
            or not 1 <= threads <= available:
        raise ValueError(
            f"threads = {threads!r}: give a whole number from 1 to {available} "
            "(numba's thread count, NUMBA_NUM_THREADS)"
        )
    return int(threads)


@contextlib.contextmanager
def _thread_count(threads: Any) -> Iterator[None]:
    wanted = _thread_count_value(threads)
    previous = numba.get_num_threads()
    numba.set_num_threads(wanted)
    # Runs differ in length (capped or diverged runs stop early, chattering ones iterate
    # KM longer), so hand them to the threads one at a time rather than in one block per
    # thread, numba's default (numba issue #2556).
    previous_chunk = numba.set_parallel_chunksize(1)
    try:
        yield
    finally:
        numba.set_parallel_chunksize(previous_chunk)
        numba.set_num_threads(previous)

