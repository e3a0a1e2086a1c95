"""Compiled closed loops: B independent runs of controller + plant, in parallel.

One run follows :func:`flexjoint_mj.closed_loop.run` step by step. With
``t_k = k·Tc`` for ``k = 0 .. N``:

1. the error ``e_k = q_ref(t_k) - q(t_k)`` of the true state enters the MRSE sum
   (eq. 22: the mean over the N + 1 samples of ``sqrt(e1² + e2²)``);
2. the measurement ``(q, dq)`` of ``t_k`` goes into the delay line, which returns that
   of ``t_{k-n}`` (the initial one while ``k < n``); the reference is not delayed.
   With sensors (``counts[C_SENSORS] = 1``) the measurement is what they read, in
   :class:`flexjoint_mj.sensors.SensorReader`'s order and arithmetic: the batch's
   noise row ``k`` added to the true angles, each rounded to whole counts
   ``Δ·rint(a/Δ)`` (half to even, as ``np.round``), the link speed the filtered
   backward difference of the quantised link angle (``Q_-1 = Q_0``, from 0); ideal
   sensors skip all of it and put the true state in, as before;
3. the controller maps reference and delayed measurement to ``u_ctrl``, limited to
   ± the controller's voltage limit; a joint with an integral gain adds its integral
   of the error first (:mod:`flexjoint_mj.integral`, operation for operation);
4. the reference feed-forward ``u_ff(t_k)`` and the disturbance ``d(t_k)`` are added
   and the plant clips the sum to its own ± voltage limit:
   ``u = clip(u_ctrl + u_ff + d)`` (a clip is counted);
5. the change ``|u_k - u_k-1|`` of each motor enters its total variation, and a
   change of sign beyond the dead band counts as a reversal;
6. ``u`` is held over the control period: the plant's *advance* integrates it
   (:mod:`flexjoint_mj.twin.advance`);
7. a non-finite state, or one whose Euclidean norm exceeds ``bound`` (as
   :data:`flexjoint_mj.closed_loop.DIVERGENCE_NORM`), stops the run: its MRSE is
   +inf and the sample of failure is reported;
8. optionally, a run also stops as soon as its running cost (the MRSE sum plus the
   weighted variation) passes a cap (see :func:`flexjoint_mj.twin.simulate_batch`'s
   ``cost_caps``).

Neither the control law nor the plant is the loop's business: each joint's voltage
comes from the controller kind's compiled law (:mod:`flexjoint_mj.twin.law`) and each
period from the plant's compiled advance (:mod:`flexjoint_mj.twin.advance`: the reduced
model or MuJoCo, RK4 or the adaptive scheme), both first-class function arguments, so
this one cached kernel runs every kind on every plant with the same semantics. A run
uses the plant handle of the thread that runs it (``numba.get_thread_id()``), so that
MuJoCo's ``mjData`` is never shared between threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange, types

from flexjoint_mj import _kernel_cache
from flexjoint_mj.adaptation import Estimator
from flexjoint_mj.twin import advance as adv
from flexjoint_mj.twin.advance import ADVANCE_TYPE, M_EVALUATIONS, M_STEP, N_MEMORY, S_PERIOD
from flexjoint_mj.twin.law import LAW_TYPE
from flexjoint_mj.twin.observer_kernels import (
    N_OBSERVER_MEMORY,
    observer_command,
    observer_feedback,
    start_observer,
)
from flexjoint_mj.twin.plant_kernels import _VLIM, N_STATE

__all__ = ["simulate_runs", "kernel", "SIMULATE_RUNS_SIGNATURE", "write_adaptive_settings",
           "JointEstimators"]



@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _saturate(value, limit):
    return min(max(value, -limit), limit)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _quantised(angle, step):
    """An angle read by an encoder of count ``step``: ``step·rint(angle/step)``, half to even.

    :func:`flexjoint_mj.sensors.quantise`'s arithmetic (``np.round`` rounds half to even
    too), so both loops read the same counts to the bit.
    """
    return step * np.rint(angle / step)


@njit(cache=True, fastmath=False, error_model="numpy")
def _blank(b, first_state, first_voltage, rec_state, rec_voltage, rec_control, rec_sensed):
    """NaN the records of run b from the given samples on (a run stopped early)."""
    for j in range(first_state, rec_state.shape[1]):
        for i in range(N_STATE):
            rec_state[b, j, i] = math.nan
    for j in range(first_state, rec_sensed.shape[1]):
        for i in range(6):
            rec_sensed[b, j, i] = math.nan
    for j in range(first_voltage, rec_voltage.shape[1]):
        for i in range(2):
            rec_voltage[b, j, i] = math.nan
            rec_control[b, j, i] = math.nan


# Layout of the kernel's small arrays (numba freezes module integers as constants).
# counts: int64; the C_SENSORS ... C_SPEED_FILTER entries are 0 (off) or 1 (on)
(C_DELAY, C_WORK_ROWS, C_WORK_COLS, C_STATE, C_PLANT_ROWS, C_PLANT_COLS, C_SENSORS,
 C_LINK_COUNTS, C_MOTOR_COUNTS, C_SPEED_FILTER, C_ADAPTIVE, C_OBSERVER, C_OBSERVER_DELAY,
 N_COUNTS) = range(14)
# settings: float64; the plant's own settings (twin/advance.py) come first
S_STEP = adv.S_STEP
# (the sensors': link and motor count steps Δ, rad, and the speed filter's α)
(S_CONTROL_LIMIT, S_BOUND, S_TV_WEIGHT, S_REVERSAL_BAND, S_LINK_STEP, S_MOTOR_STEP,
 S_ALPHA, S_ADAPT_ALPHA, S_ADAPT_NOISE_VAR, S_ADAPT_JOINT1) = range(adv.N_SETTINGS,
                                                                   adv.N_SETTINGS + 10)
# (the adaptive feed-forward's, flexjoint_mj.adaptation: the regressor filter's α and
# the equation error's variance ν², then per joint, from S_ADAPT_JOINT1 and
# S_ADAPT_JOINT2, its nominal a, b, c, its gear ratio r and the prior variances of a, b, c)
A_NOMINAL, A_RATIO, A_PRIOR, N_ADAPT_SETTINGS = 0, 3, 4, 7
S_ADAPT_JOINT2 = S_ADAPT_JOINT1 + N_ADAPT_SETTINGS
# (the observer's: the motors' limit its model knows, V)
S_OBSERVER_LIMIT = S_ADAPT_JOINT2 + N_ADAPT_SETTINGS
N_SETTINGS = S_OBSERVER_LIMIT + 1
# The estimator's memory per joint (_estimate): last rotor angle, deflection and speed,
# the filtered voltage and regressor (3), the estimate (3) and its covariance (3 x 3)
(E_ANGLE, E_DEFLECTION, E_SPEED, E_VOLTAGE, E_REGRESSOR, E_THETA, E_COVARIANCE,
 N_ESTIMATOR) = 0, 1, 2, 3, 4, 7, 10, 19
# out: float64 per run
O_MRSE, O_COST, O_TV1, O_TV2, O_REV1, O_REV2, O_CLIPPED, O_EVALUATIONS, N_OUT = (
    0, 1, 2, 3, 4, 5, 6, 7, 8)
# flags: int64 per run
F_FAILED_AT, F_CAPPED_AT, N_FLAGS = 0, 1, 2


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _with_integral(u0, integral, gain, error, added, period, control_limit, plant_limit):
    """One joint's integral action: ``(u, integral)`` after the law's ``u0``.

    :func:`flexjoint_mj.integral.integral_step`'s arithmetic, operation for operation.
    """
    wanted = u0 + integral
    u = _saturate(wanted, control_limit)
    total = u + added
    high = wanted > control_limit or total > plant_limit
    low = wanted < -control_limit or total < -plant_limit
    if not ((high and error > 0.0) or (low and error < 0.0)):
        integral = integral + period * gain * error
    return u, integral


def write_adaptive_settings(model, period_s: float, settings: np.ndarray) -> None:
    """Write the adaptive feed-forward's entries of ``settings`` (``S_ADAPT_*``).

    The numbers :class:`flexjoint_mj.adaptation.Estimator` starts from, computed by it:
    the filter's α, ν², and per joint the nominal ``(a, b, c)``, ``r`` and the prior
    variances of the feed-forward's ``model`` (a :class:`~flexjoint_mj.params.PlantParams`).
    """
    estimator = Estimator(model, period_s, 1)
    settings[S_ADAPT_ALPHA] = estimator.alpha
    settings[S_ADAPT_NOISE_VAR] = estimator.noise_var
    for joint, base in enumerate((S_ADAPT_JOINT1, S_ADAPT_JOINT2)):
        for i in range(3):
            settings[base + A_NOMINAL + i] = estimator.nominal[joint, i]
            settings[base + A_PRIOR + i] = estimator.covariance[0, joint, i, i]
        settings[base + A_RATIO] = estimator.gear_ratio[joint]


class JointEstimators:
    """Both joints' estimators of one run in the kernel's own compiled arithmetic.

    What the per-step loop (:func:`flexjoint_mj.closed_loop.run`) calls, once per
    control period, so that it runs the adaptive feed-forward as the compiled twin does
    without numpy's per-call cost on arrays of two.

    Parameters
    ----------
    model : PlantParams
        The feed-forward's model.
    period_s : float
        The control period, s.
    """

    def __init__(self, model, period_s: float) -> None:
        self.period_s = float(period_s)
        self.settings = np.zeros(N_SETTINGS)
        write_adaptive_settings(model, self.period_s, self.settings)
        self.memory = np.empty((2, N_ESTIMATOR))
        _start_estimator(self.memory[0], self.settings, S_ADAPT_JOINT1)
        _start_estimator(self.memory[1], self.settings, S_ADAPT_JOINT2)

    def correction(self, sample: int, link, rotor, voltage) -> tuple[float, float]:
        """Take measurement ``sample`` (both joints); return the corrections, V."""
        period = self.period_s
        return (_estimate(self.memory[0], self.settings, S_ADAPT_JOINT1, sample,
                          float(link[0]), float(rotor[0]), float(voltage[0]), period),
                _estimate(self.memory[1], self.settings, S_ADAPT_JOINT2, sample,
                          float(link[1]), float(rotor[1]), float(voltage[1]), period))

    @property
    def estimate(self) -> np.ndarray:
        """Both joints' current ``(a, b, c)``, ``(2, 3)``."""
        return self.memory[:, E_THETA:E_THETA + 3].copy()


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _start_estimator(memory, settings, base):
    """Fill one joint's estimator memory (``E_*``) with its prior (settings from ``base``)."""
    for i in range(N_ESTIMATOR):
        memory[i] = 0.0
    for i in range(3):
        memory[E_THETA + i] = settings[base + A_NOMINAL + i]
        memory[E_COVARIANCE + 4 * i] = settings[base + A_PRIOR + i]


@njit(cache=True, fastmath=False, error_model="numpy")
def _estimate(memory, settings, base, j, link, rotor, voltage, period):
    """One joint's estimator takes measurement ``j``; return the feed-forward's correction, V.

    :class:`flexjoint_mj.adaptation.Estimator`'s ``update`` then ``correction_v``,
    operation for operation: ``link``, ``rotor`` the measured angles of sample ``j``,
    ``voltage`` the one the motor received over the period that ended there.
    """
    deflection = settings[base + A_RATIO] * rotor - link
    if j >= 1:
        speed = (rotor - memory[E_ANGLE]) / period
        if j >= 2:
            a = settings[S_ADAPT_ALPHA]
            memory[E_VOLTAGE] = a * memory[E_VOLTAGE] + (1.0 - a) * voltage
            r0 = (speed - memory[E_SPEED]) / period
            r2 = 0.5 * (deflection + memory[E_DEFLECTION])
            memory[E_REGRESSOR] = a * memory[E_REGRESSOR] + (1.0 - a) * r0
            memory[E_REGRESSOR + 1] = a * memory[E_REGRESSOR + 1] + (1.0 - a) * speed
            memory[E_REGRESSOR + 2] = a * memory[E_REGRESSOR + 2] + (1.0 - a) * r2
            if j >= 3:
                phi0 = memory[E_REGRESSOR]
                phi1 = memory[E_REGRESSOR + 1]
                phi2 = memory[E_REGRESSOR + 2]
                c = E_COVARIANCE
                pp0 = memory[c] * phi0 + memory[c + 1] * phi1 + memory[c + 2] * phi2
                pp1 = memory[c + 3] * phi0 + memory[c + 4] * phi1 + memory[c + 5] * phi2
                pp2 = memory[c + 6] * phi0 + memory[c + 7] * phi1 + memory[c + 8] * phi2
                den = settings[S_ADAPT_NOISE_VAR] + phi0 * pp0 + phi1 * pp1 + phi2 * pp2
                g0, g1, g2 = pp0 / den, pp1 / den, pp2 / den
                t = E_THETA
                residual = memory[E_VOLTAGE] - (memory[t] * phi0 + memory[t + 1] * phi1
                                                + memory[t + 2] * phi2)
                memory[t] = memory[t] + g0 * residual
                memory[t + 1] = memory[t + 1] + g1 * residual
                memory[t + 2] = memory[t + 2] + g2 * residual
                memory[c] = memory[c] - g0 * pp0
                memory[c + 1] = memory[c + 1] - g0 * pp1
                memory[c + 2] = memory[c + 2] - g0 * pp2
                memory[c + 3] = memory[c + 3] - g1 * pp0
                memory[c + 4] = memory[c + 4] - g1 * pp1
                memory[c + 5] = memory[c + 5] - g1 * pp2
                memory[c + 6] = memory[c + 6] - g2 * pp0
                memory[c + 7] = memory[c + 7] - g2 * pp1
                memory[c + 8] = memory[c + 8] - g2 * pp2
        memory[E_SPEED] = speed
    memory[E_ANGLE] = rotor
    memory[E_DEFLECTION] = deflection
    if j < 1:
        return 0.0
    return ((memory[E_THETA + 1] - settings[base + A_NOMINAL + 1]) * memory[E_SPEED]
            + (memory[E_THETA + 2] - settings[base + A_NOMINAL + 2]) * memory[E_DEFLECTION])


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _decided(value, band, previous):
    """The sign of a voltage with a dead band: +1 above it, -1 below, else the previous."""
    if value > band:
        return 1
    if value < -band:
        return -1
    return previous


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _finish(out, b, mrse, cost, tv1, tv2, reversals1, reversals2, clipped, memory):
    """Write run b's figures into ``out`` (``O_*`` columns)."""
    out[b, O_MRSE] = mrse
    out[b, O_COST] = cost
    out[b, O_TV1], out[b, O_TV2] = tv1, tv2
    out[b, O_REV1], out[b, O_REV2] = reversals1, reversals2
    out[b, O_CLIPPED] = clipped
    out[b, O_EVALUATIONS] = memory[M_EVALUATIONS]


@njit(cache=True, fastmath=False, error_model="numpy")
def _run_one(b, thread, law, advance, mode, ints, floats, controllers, gains, plant, x0,
             q_ref, dq_ref, added, u_kind, noise, handles, models, counts, settings, sum_caps,
             observer, planned, feedback, record, out, flags, rec_state, rec_voltage,
             rec_control, rec_sensed):
    steps = q_ref.shape[0] - 1
    delay_steps = counts[C_DELAY]
    period = settings[S_PERIOD]
    control_limit, bound = settings[S_CONTROL_LIMIT], settings[S_BOUND]
    tv_weight, band = settings[S_TV_WEIGHT], settings[S_REVERSAL_BAND]
    sensing = counts[C_SENSORS] != 0
    link_counts, motor_counts = counts[C_LINK_COUNTS] != 0, counts[C_MOTOR_COUNTS] != 0
    speed_filter = counts[C_SPEED_FILTER] != 0
    link_step, motor_step = settings[S_LINK_STEP], settings[S_MOTOR_STEP]
    alpha = settings[S_ALPHA]
    recording_sensed = record and sensing
    # The speed filter's memory: the previous quantised link angles and estimates.
    previous1, previous2, speed1, speed2 = 0.0, 0.0, 0.0, 0.0
    m1, m2, d1, d2 = 0.0, 0.0, 0.0, 0.0  # the measurement of t_k (with sensors)
    r1, r2 = 0.0, 0.0  # the rotor angles of it
    p = plant[b]
    plant_limit = p[_VLIM]
    handle = handles[thread, models[b]]
    # The plant's memory: the state first, then what its integrator keeps between periods.
    memory = np.zeros(N_MEMORY)
    for i in range(N_STATE):
        memory[i] = x0[b, i]
    memory[M_STEP] = period
    plant_settings = settings[0:adv.N_SETTINGS]
    plant_work = np.empty((counts[C_PLANT_ROWS], counts[C_PLANT_COLS]))
    work = np.empty((counts[C_WORK_ROWS], counts[C_WORK_COLS]))
    state = np.zeros((2, max(counts[C_STATE], 1)))
    state1, state2 = state[0], state[1]
    # Ring buffer of measurements (q1, q2, dq1, dq2, qm1, qm2); prefilled with the initial
    # one, slot (k + 1) mod (n + 1) then always holds the sample of t_{k-n}.
    line = np.empty((delay_steps + 1, 6))
    for s in range(delay_steps + 1):
        line[s, 0], line[s, 1], line[s, 2], line[s, 3] = memory[0], memory[1], memory[4], memory[5]
        line[s, 4], line[s, 5] = memory[2], memory[3]
    # The adaptive feed-forward's estimators (flexjoint_mj.adaptation), and the voltages
    # the motors received, by period: slot k mod (n + 1) holds that of period k - n - 1
    # until period k's replaces it.
    adaptive = counts[C_ADAPTIVE] != 0
    estimator1, estimator2 = np.empty(N_ESTIMATOR), np.empty(N_ESTIMATOR)
    _start_estimator(estimator1, settings, S_ADAPT_JOINT1)
    _start_estimator(estimator2, settings, S_ADAPT_JOINT2)
    received = np.zeros((delay_steps + 1, 2))
    total = 0.0  # sum of sqrt(e1² + e2²), eq. (22)
    variation = 0.0  # sum of |u_k - u_k-1| over both motors, weighted into the cost
    tv1, tv2 = 0.0, 0.0
    reversals1, reversals2 = 0, 0
    sign1, sign2 = 0, 0
    clipped = 0
    last1, last2 = 0.0, 0.0
    row1 = controllers[b, 0]
    row2 = controllers[b, 1]
    gain1, gain2 = gains[b, 0], gains[b, 1]
    integral1, integral2 = 0.0, 0.0  # the integral action's voltages, V
    # The observer-based feedback (flexjoint_mj.observer, twin/observer_kernels.py).
    observing = counts[C_OBSERVER] != 0
    observer_delay = counts[C_OBSERVER_DELAY]
    observer_memory = np.empty(N_OBSERVER_MEMORY)
    start_observer(observer_memory)
    deviations = np.zeros((steps + 1 if observing else 1, 2))
    gains_row = feedback[b]
    for k in range(steps + 1):
        e1 = q_ref[k, 0] - memory[0]
        e2 = q_ref[k, 1] - memory[1]
        total += math.sqrt(e1 * e1 + e2 * e2)
        if record:
            for i in range(N_STATE):
                rec_state[b, k, i] = memory[i]
        if sensing:
            # What the sensors read at t_k (SensorReader.read, operation for operation).
            m1, m2 = memory[0] + noise[k, 0], memory[1] + noise[k, 1]
            if link_counts:
                m1, m2 = _quantised(m1, link_step), _quantised(m2, link_step)
            r1, r2 = memory[2] + noise[k, 2], memory[3] + noise[k, 3]
            if motor_counts:
                r1, r2 = _quantised(r1, motor_step), _quantised(r2, motor_step)
            if speed_filter:
                if k == 0:
                    previous1, previous2 = m1, m2
                speed1 = alpha * speed1 + (1.0 - alpha) * (m1 - previous1) / period
                speed2 = alpha * speed2 + (1.0 - alpha) * (m2 - previous2) / period
                previous1, previous2 = m1, m2
                d1, d2 = speed1, speed2
            else:
                d1, d2 = memory[4], memory[5]
            if recording_sensed:
                rec_sensed[b, k, 0], rec_sensed[b, k, 1] = m1, m2
                rec_sensed[b, k, 2], rec_sensed[b, k, 3] = r1, r2
                rec_sensed[b, k, 4], rec_sensed[b, k, 5] = d1, d2
        # Both sums only grow: once their weighted total passes the cap, the run's cost
        # is certain to exceed it. With no weight the test is the MRSE sum's alone.
        if total + tv_weight * variation > sum_caps[b]:
            flags[b, F_CAPPED_AT] = k
            flags[b, F_FAILED_AT] = -1
            _finish(out, b, total / (steps + 1), (total + tv_weight * variation) / (steps + 1),
                    tv1, tv2, reversals1, reversals2, clipped, memory)
            if record:
                _blank(b, k + 1, k, rec_state, rec_voltage, rec_control, rec_sensed)
            return
        if k == steps:
            break
        slot = k % (delay_steps + 1)
        if sensing:
            # The first reading fills the line (the per-step loop's initial measurement).
            first, last = (0, delay_steps) if k == 0 else (slot, slot)
            for s in range(first, last + 1):
                line[s, 0], line[s, 1], line[s, 2], line[s, 3] = m1, m2, d1, d2
                line[s, 4], line[s, 5] = r1, r2
        else:
            line[slot, 0], line[slot, 1] = memory[0], memory[1]
            line[slot, 2], line[slot, 3] = memory[4], memory[5]
            line[slot, 4], line[slot, 5] = memory[2], memory[3]
        seen = (k + 1) % (delay_steps + 1)
        error1 = q_ref[k, 0] - line[seen, 0]
        error2 = q_ref[k, 1] - line[seen, 1]
        # Feed-forward plus disturbance (summed before the loop, as closed_loop.run sums
        # them), with the adaptive feed-forward's correction from the measurement seen.
        added1, added2 = added[k, 0], added[k, 1]
        correction1, correction2 = 0.0, 0.0
        if adaptive and k >= delay_steps:
            sample = k - delay_steps
            before1 = received[slot, 0] if sample >= 1 else 0.0
            before2 = received[slot, 1] if sample >= 1 else 0.0
            correction1 = _estimate(estimator1, settings, S_ADAPT_JOINT1, sample,
                                    line[seen, 0], line[seen, 4], before1, period)
            correction2 = _estimate(estimator2, settings, S_ADAPT_JOINT2, sample,
                                    line[seen, 1], line[seen, 5], before2, period)
            added1 = added1 + correction1
            added2 = added2 + correction2
        if observing:
            # The law acts on the observed error from the planned state; the observer's
            # feedback joins it within the controller's limit.
            o1, o2, q1, q2, dq1, dq2 = observer_feedback(
                observer, planned, gains_row, observer_memory, deviations, k, observer_delay,
                period, line[seen, 0], line[seen, 1], line[seen, 4], line[seen, 5])
            u1 = _saturate(law(row1, planned[k, 0] - q1, planned[k, 4] - dq1, u_kind[k, 0],
                               control_limit, period, mode, ints, floats, state1, work) + o1,
                           control_limit)
            u2 = _saturate(law(row2, planned[k, 1] - q2, planned[k, 5] - dq2, u_kind[k, 1],
                               control_limit, period, mode, ints, floats, state2, work) + o2,
                           control_limit)
        else:
            u1 = law(row1, error1, dq_ref[k, 0] - line[seen, 2],
                     u_kind[k, 0], control_limit, period, mode, ints, floats, state1, work)
            u2 = law(row2, error2, dq_ref[k, 1] - line[seen, 3],
                     u_kind[k, 1], control_limit, period, mode, ints, floats, state2, work)
        if gain1 != 0.0:
            u1, integral1 = _with_integral(u1, integral1, gain1, error1, added1, period,
                                           control_limit, plant_limit)
        if gain2 != 0.0:
            u2, integral2 = _with_integral(u2, integral2, gain2, error2, added2, period,
                                           control_limit, plant_limit)
        if observing:
            # What the controller commanded: its voltage, its feed-forward and its own
            # correction, not the disturbance.
            observer_command(planned, observer_memory, deviations, k,
                             settings[S_OBSERVER_LIMIT], u1 + planned[k, 10] + correction1,
                             u2 + planned[k, 11] + correction2)
        # They join the controller's voltage before the plant's own limit.
        w1 = u1 + added1
        w2 = u2 + added2
        v1 = _saturate(w1, plant_limit)
        v2 = _saturate(w2, plant_limit)
        received[slot, 0], received[slot, 1] = v1, v2
        if v1 != w1 or v2 != w2:
            clipped += 1
        if k > 0:
            change1, change2 = abs(v1 - last1), abs(v2 - last2)
            tv1 += change1
            tv2 += change2
            variation += change1 + change2
        decided1, decided2 = _decided(v1, band, sign1), _decided(v2, band, sign2)
        if decided1 * sign1 < 0:
            reversals1 += 1
        if decided2 * sign2 < 0:
            reversals2 += 1
        sign1, sign2 = decided1, decided2
        last1, last2 = v1, v2
        if record:
            rec_control[b, k, 0], rec_control[b, k, 1] = u1, u2
            rec_voltage[b, k, 0], rec_voltage[b, k, 1] = v1, v2
            if k == steps - 1:
                # The last sample repeats the last voltage so that all series align.
                rec_control[b, k + 1, 0], rec_control[b, k + 1, 1] = u1, u2
                rec_voltage[b, k + 1, 0], rec_voltage[b, k + 1, 1] = v1, v2
        # A failed period leaves NaN in the state, which the test below catches.
        advance(memory, v1, v2, p, plant_settings, handle, plant_work)
        norm_sq = 0.0
        for i in range(N_STATE):
            norm_sq += memory[i] * memory[i]
        # As closed_loop.run: the Euclidean norm against the bound; NaN fails too.
        if not norm_sq < bound * bound:
            flags[b, F_FAILED_AT] = k + 1
            flags[b, F_CAPPED_AT] = -1
            _finish(out, b, math.inf, math.inf, tv1, tv2, reversals1, reversals2, clipped,
                    memory)
            if record:
                _blank(b, k + 1, k + 1, rec_state, rec_voltage, rec_control, rec_sensed)
            return
    flags[b, F_FAILED_AT] = -1
    flags[b, F_CAPPED_AT] = -1
    _finish(out, b, total / (steps + 1), (total + tv_weight * variation) / (steps + 1),
            tv1, tv2, reversals1, reversals2, clipped, memory)


_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_F3 = types.float64[:, :, ::1]
_I1 = types.int64[::1]
_I2 = types.int64[:, ::1]
_P3 = types.intp[:, :, ::1]
SIMULATE_RUNS_SIGNATURE = types.void(
    LAW_TYPE, ADVANCE_TYPE, types.int64, _I2, _F2,  # law, advance, mode, ints, floats
    _F3, _F2, _F2, _F2,  # controllers, gains, plant, x0
    _F2, _F2, _F2, _F2, _F2,  # q_ref, dq_ref, added, u_kind, noise
    _P3, _I1,  # handles, models
    _I1, _F1, _F1,  # counts, settings, sum_caps
    _F2, _F2, _F3, types.boolean,  # observer, planned, feedback, record
    _F2, _I2, _F3, _F3, _F3, _F3)  # out, flags, rec_state, rec_voltage, rec_control, rec_sensed
"""The kernel's one signature: the law and the plant's advance travel as typed function
pointers, so one compiled and cached kernel serves every kind on every plant (numba
caches a kernel taking a function only for such a type, not for each function's own
dispatcher type)."""


@njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def simulate_runs(law, advance, mode, ints, floats, controllers, gains, plant, x0, q_ref,
                  dq_ref, added, u_kind, noise, handles, models, counts, settings, sum_caps,
                  observer, planned, feedback, record, out, flags, rec_state, rec_voltage,
                  rec_control, rec_sensed):
    """Run the B closed loops, writing their figures, failure steps and (optionally) series.

    Parameters
    ----------
    law : first-class function of :data:`~flexjoint_mj.twin.law.LAW_SIGNATURE`
        The kind's joint law.
    advance : first-class function of :data:`~flexjoint_mj.twin.advance.ADVANCE_SIGNATURE`
        The plant: integrates one control period.
    mode : int
        The law's ``mode`` (the fuzzy kinds' reducer code).
    ints, floats : int64[r, c], float64[r, c]
        The law's constants (the fuzzy rule base).
    controllers : float64[B, 2, P]
        Per run, both joints' parameter blocks (contract vector layout).
    gains : float64[B, 2]
        Per run, both joints' integral gains, V/(rad·s) (0: no integral action).
    plant : float64[B, N_PARAMS]
        Per run, the plant row of :func:`~flexjoint_mj.twin.plant_kernels.pack_params`.
    x0 : float64[B, 10]
        Initial states.
    q_ref, dq_ref : float64[N + 1, 2]
        Reference angles (rad) and rates (rad/s) at the samples.
    added : float64[N + 1, 2]
        Reference feed-forward plus disturbance, added to the controller's output at
        each sample, V.
    u_kind : float64[N + 1, 2]
        The kind's own input at each sample, V (zeros when unused).
    noise : float64[N + 1, 4] or float64[0, 4]
        The sensors' angle noise at each sample (link 1, link 2, rotor 1, rotor 2), rad,
        the same for every run (:func:`flexjoint_mj.sensors.noise_samples`); read only
        with sensors (``counts[C_SENSORS] = 1``), empty otherwise.
    handles : intp[T, M, K]
        The advance's handle per worker thread (at least numba's thread count) and
        distinct plant (``K`` may be 0).
    models : int64[B]
        Per run, its plant's index into the second axis of ``handles``.
    counts : int64[N_COUNTS]
        Delay in control periods, the law's scratch shape, its state size per joint,
        the plant's scratch shape, then whether sensors are read at all, and whether
        link angles, rotor angles are quantised and the link speed is estimated (0 or
        1 each) (``C_*`` indices).
    settings : float64[N_SETTINGS]
        The advance's settings (control period and RK4 step, s), then the controller
        limit (V), the divergence bound on the state's norm, the cost's weight of the
        voltage variation (rad/V), the dead band of the reversal count (V), the link and
        rotor count steps ``Δ`` (rad) and the speed filter's ``α`` (``S_*`` indices).
    sum_caps : float64[B]
        Per run, a cap on the running cost sum ``sum sqrt(e1² + e2²) + weight · sum |Δu|``:
        once it is exceeded the run stops (``inf``: never).
    observer, planned, feedback : float64[14, 20], float64[N + 1, 12], float64[B, 2, 16]
        The observer-based feedback (:mod:`flexjoint_mj.twin.observer_kernels`), read
        when ``counts[C_OBSERVER] = 1`` (its told delay in ``counts[C_OBSERVER_DELAY]``,
        its voltage limit in ``settings[S_OBSERVER_LIMIT]``); one-row placeholders
        otherwise.
    record : bool
        Whether to fill the ``rec_*`` arrays.
    out : float64[B, N_OUT]
        Receives per run (``O_*``): MRSE (+inf on failure), cost (the sum above over
        N + 1), total variation of each motor's voltage (V), reversals of each (count,
        with the dead band), the samples where the plant's limit clipped, and the
        plant's right-hand-side evaluations.
    flags : int64[B, N_FLAGS]
        Receives the sample of the first failed state and the sample at which the sum
        passed its cap, -1 where there is none (``F_*``); a capped run's figures are
        those reached there (its MRSE and cost are then lower bounds).
    rec_state : float64[B, N + 1, 10]
        Receives the states (``(0, 0, 10)`` when not recording).
    rec_voltage, rec_control : float64[B, N + 1, 2]
        Receive plant and controller voltages (``(0, 0, 2)`` when not recording).
    rec_sensed : float64[B, N + 1, 6]
        Receives what the sensors read before the delay line, ``q1, q2, qm1, qm2, dq1,
        dq2`` (``(0, 0, 6)`` when not recording or with ideal sensors).
    """
    for b in prange(controllers.shape[0]):
        _run_one(b, numba.get_thread_id(), law, advance, mode, ints, floats, controllers,
                 gains, plant, x0, q_ref, dq_ref, added, u_kind, noise, handles, models, counts,
                 settings, sum_caps, observer, planned, feedback, record, out, flags,
                 rec_state, rec_voltage, rec_control, rec_sensed)


_compiled = False


def kernel():
    """Return :func:`simulate_runs` compiled (or loaded from numba's cache) for its signature.

    The kernel compiles the layout of :mod:`flexjoint_mj.twin.advance` in (numba issue
    #1833, see :mod:`flexjoint_mj._kernel_cache`), so a stale cache is dropped first.
    Further compilation is then disabled, so that a law's and an advance's dispatchers
    convert to their function types rather than specialising (and recompiling) the
    kernel per law. Done on first use, not on import, so that importing the twin stays
    cheap.
    """
    global _compiled
    if not _compiled:
        _kernel_cache.drop_stale((simulate_runs, _run_one), ("flexjoint_mj.twin.advance",
                                                               "flexjoint_mj.twin.plant_kernels"),
                                 "loop_kernels.dependencies.sha256")
        simulate_runs.compile(SIMULATE_RUNS_SIGNATURE)
        simulate_runs.disable_compile()
        _compiled = True
    return simulate_runs
