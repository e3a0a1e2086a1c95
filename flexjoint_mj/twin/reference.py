"""The readable numpy path of the twin: all B closed loops advanced together, step by step.

It spells out the closed loop of :func:`flexjoint_mj.closed_loop.run` with the
package's own numpy pieces (the delay line of :mod:`flexjoint_mj.signals`, the kind's
batched numpy law, :attr:`flexjoint_mj.kinds.TwinLaw.numpy` (for the fuzzy kinds the
batched core of :mod:`flexjoint_mj.fuzzy.inference`), the adaptive scheme of
:mod:`flexjoint_mj.integration` or RK4 of :mod:`flexjoint_mj.dynamics`, the MRSE of
:mod:`flexjoint_mj.metrics`), vectorised
over the runs instead of looping over them. The compiled kernels are tested against
it; it is about a hundred times slower than they are. It is also how a kind without
a compiled law runs.
"""

from __future__ import annotations

import numpy as np

from flexjoint_mj.adaptation import Estimator
from flexjoint_mj.dynamics import rk4_step
from flexjoint_mj.integral import has_integral, integral_step
from flexjoint_mj.integration import IntegrationCounts, advance_period
from flexjoint_mj.metrics import mrse as mean_root_squared_error
from flexjoint_mj.metrics import sign_changes, total_variation
from flexjoint_mj.observer import ObserverRun
from flexjoint_mj.sensors import SensorReader
from flexjoint_mj.signals import DelayLine
from flexjoint_mj.twin.problem import Problem

__all__ = ["run_reference"]


def _controller_voltage(problem: Problem, rows: np.ndarray, k: int, seen: np.ndarray,
                        state: np.ndarray, observer: ObserverRun | None) -> np.ndarray:
    """Voltages ``(B, 2)`` of all controllers at step ``k`` from delayed states ``seen``."""
    limit = problem.controllers.voltage_limit
    if observer is None:
        z1 = problem.q_ref[k] - seen[:, 0:2]  # eq. (32)
        z2 = problem.dq_ref[k] - seen[:, 4:6]  # eq. (33)
        return problem.law.numpy(rows, z1, z2, problem.kind_input_v[k], limit,
                                 problem.scenario.control_period_s, state)
    # The law acts on the observed error from the planned state; the observer's
    # feedback joins it within the controllers' limit.
    u_observer, observed = observer.feedback_voltage(k, seen[:, 0:4])
    plan = observer.planned[k]
    u = problem.law.numpy(rows, plan[0:2] - observed[:, 0:2], plan[4:6] - observed[:, 2:4],
                          problem.kind_input_v[k], limit, problem.scenario.control_period_s,
                          state)
    return np.clip(u + u_observer, -limit, limit)


def _correction(estimator: Estimator | None, sample: int, seen: np.ndarray,
                voltage: np.ndarray) -> np.ndarray | float:
    """The adaptive feed-forward's correction from the measurement of ``sample`` (0 without
    one, or while the delay line still holds the initial measurement)."""
    if estimator is None or sample < 0:
        return 0.0
    estimator.update(seen[:, 0:2], seen[:, 2:4],
                     voltage[:, sample - 1] if sample >= 1 else np.zeros((seen.shape[0], 2)))
    return estimator.correction_v()


def _observer(problem: Problem) -> ObserverRun | None:
    if problem.observer is None:
        return None
    return ObserverRun(problem.observer, problem.feedback, problem.planned[:, 0:10],
                       problem.planned[:, 10:12], problem.feedforward_model.voltage_limit)


def run_reference(problem: Problem) -> dict[str, np.ndarray]:
    """Run every closed loop of ``problem`` in numpy and return the records.

    Parameters
    ----------
    problem : Problem
        From :func:`flexjoint_mj.twin.problem.prepare`.

    Returns
    -------
    dict of str to ndarray
        ``mrse`` and ``cost`` (B,) (+inf for a failed run), ``total_variation`` and
        ``reversals`` (B, 2), ``clipped`` (B,), ``failed_at`` (B,) (sample index of
        the first failed state, -1 if none), ``state`` (B, N + 1, 10), ``voltage`` and
        ``controller_voltage`` (B, N + 1, 2), ``evaluations`` (B,) of the plant's
        right-hand side, and with sensors ``sensed`` (B, N + 1, 6), what they read; the
        rows after a failure are NaN (and the voltage figures count the periods before
        it).
    """
    runs, steps = problem.runs, problem.steps
    period = problem.scenario.control_period_s
    rows = problem.controllers.joint_rows()
    law_state = np.zeros((runs, 2, problem.law.state_size))
    plant_limit = np.array([p.voltage_limit for p in problem.plants])[:, None]
    gains = problem.controllers.integral_rows()
    integrating = has_integral(gains)
    integral = np.zeros((runs, 2))  # the integral action's voltages (flexjoint_mj.integral)
    # Runs that share a plant are integrated together, one rk4_step call per plant.
    groups: dict[int, list[int]] = {}
    for index, plant in enumerate(problem.plants):
        groups.setdefault(id(plant), []).append(index)
    plant_groups = [(problem.plants[members[0]], np.array(members))
                    for members in groups.values()]

    state = np.full((runs, steps + 1, 10), np.nan)
    voltage = np.full((runs, steps + 1, 2), np.nan)
    control = np.full((runs, steps + 1, 2), np.nan)
    failed_at = np.full(runs, -1, dtype=np.int64)
    clipped = np.zeros(runs)
    x = problem.x0.copy()
    state[:, 0] = x
    # Each run's proposed step of the adaptive scheme, and the work it does.
    proposal = np.full(runs, period)
    counts = IntegrationCounts((runs,))
    adaptive = problem.integrator == "ark"
    # Stage 1 at the initial state, which the compiled kernels count once and then keep
    # from period to period (this path recomputes it, to the same numbers).
    counts.evaluations += int(adaptive)
    # Sensors: every run read as closed_loop.run reads it (one reader for the batch, the
    # same noise for every run, a speed filter per run).
    reader = (None if problem.sensors.ideal
              else SensorReader(problem.sensors, period, steps + 1))
    sensed = None if reader is None else np.full((runs, steps + 1, 6), np.nan)
    if reader is not None:
        reading = reader.read(0, x)
        sensed[:, 0] = reading[:, 0:6]
    line = DelayLine(problem.delay_s, period, x if reader is None else reading)
    limit_sq = problem.divergence_bound ** 2
    # The adaptive feed-forward (flexjoint_mj.adaptation): each measurement seen, with the
    # voltage the motors received over the period before it.
    delay = problem.delay_steps
    estimator = (Estimator(problem.feedforward_model, period, runs) if problem.adaptive
                 else None)
    observer = _observer(problem)
    with np.errstate(invalid="ignore", over="ignore"):
        for k in range(steps):
            seen = line.push(x if reader is None else reading)
            u = _controller_voltage(problem, rows, k, seen, law_state, observer)
            added = problem.added_v[k]
            correction = _correction(estimator, k - delay, seen, voltage)
            added = added + correction
            if integrating:
                u, integral = integral_step(u, integral, gains, problem.q_ref[k] - seen[:, 0:2],
                                            added, period,
                                            problem.controllers.voltage_limit, plant_limit)
            if observer is not None:
                observer.commanded_voltage(k, u + observer.feedforward[k] + correction)
            wanted = u + added
            v = np.clip(wanted, -plant_limit, plant_limit)
            clipped += np.any(v != wanted, axis=-1) & (failed_at < 0)
            control[:, k], voltage[:, k] = u, v
            if adaptive:
                for plant, group in plant_groups:
                    members = group[failed_at[group] < 0]  # a failed run stays NaN
                    work = IntegrationCounts((members.size,))
                    x[members], proposal[members] = advance_period(
                        x[members], v[members], period, proposal[members], plant, work)
                    counts.evaluations[members] += work.evaluations
            else:
                for _ in range(problem.substeps):
                    for plant, members in plant_groups:
                        x[members] = rk4_step(x[members], v[members], problem.timestep_s,
                                              plant)
                counts.evaluations += 4 * problem.substeps
            # NaN fails the comparison too; a failed run stays NaN from here on.
            newly = (failed_at < 0) & ~(np.sum(x * x, axis=-1) < limit_sq)
            failed_at[newly] = k + 1
            x[failed_at >= 0] = np.nan
            state[:, k + 1] = x
            if reader is not None:
                reading = reader.read(k + 1, x)
                sensed[:, k + 1] = reading[:, 0:6]
        control[:, steps], voltage[:, steps] = control[:, steps - 1], voltage[:, steps - 1]
    for index in np.flatnonzero(failed_at >= 0):
        control[index, failed_at[index]:] = np.nan
        voltage[index, failed_at[index]:] = np.nan
    error = problem.q_ref - state[:, :, 0:2]
    mrse = mean_root_squared_error(error)
    mrse[failed_at >= 0] = np.inf
    # The voltage figures of the held periods before any failure (NaN rows dropped).
    variation = np.zeros((runs, 2))
    reversals = np.zeros((runs, 2))
    for index in range(runs):
        held = voltage[index, :steps]
        held = held[~np.isnan(held[:, 0])]
        if held.shape[0] >= 2:
            # The repeated last row adds no variation and no reversal.
            variation[index] = total_variation(np.vstack([held, held[-1:]]))
            reversals[index] = sign_changes(held, problem.reversal_band_v)
    cost = mrse + problem.variation_weight * np.sum(variation, axis=-1) / (steps + 1)
    records = {"mrse": mrse, "cost": cost, "total_variation": variation,
               "reversals": reversals, "clipped": clipped, "failed_at": failed_at,
               "state": state, "voltage": voltage, "controller_voltage": control,
               "evaluations": counts.evaluations}
    if sensed is not None:
        records["sensed"] = sensed
    return records
