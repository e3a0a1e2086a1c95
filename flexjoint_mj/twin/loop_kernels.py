"""Compiled closed loops: B independent runs of controller + analytic plant, in parallel.

One run follows :func:`flexjoint_mj.closed_loop.run` step by step. With
``t_k = k·Tc`` for ``k = 0 .. N``:

1. the error ``e_k = q_ref(t_k) - q(t_k)`` of the true state enters the MRSE sum
   (eq. 22: the mean over the N + 1 samples of ``sqrt(e1² + e2²)``);
2. the measurement ``(q, dq)`` of ``t_k`` goes into the delay line, which returns that
   of ``t_{k-n}`` (the initial one while ``k < n``); the reference is not delayed;
3. the controller maps reference and delayed measurement to ``u_ctrl``, limited to
   ± the controller's voltage limit;
4. the disturbance ``d(t_k)`` is added and the plant clips the sum to its own
   ± voltage limit: ``u = clip(u_ctrl + d)``;
5. ``u`` is held over the control period: ``substeps`` RK4 steps of ``dt``;
6. a non-finite state, or one whose Euclidean norm exceeds ``bound`` (as
   :data:`flexjoint_mj.closed_loop.DIVERGENCE_NORM`), stops the run: its MRSE is
   +inf and the sample of failure is reported;
7. optionally, a run also stops as soon as its running MRSE sum passes a cap (see
   :func:`flexjoint_mj.twin.simulate_batch`'s ``mrse_caps``).

Per-joint control laws (``kind``): T1 or IT2 fuzzy (eq. 31, 23: ``x = clip([k1·z1,
k2·z2], -1, 1)``, ``u = k0·y``, the inference by the kernels of
:mod:`flexjoint_mj.fuzzy.compiled`), or PD ``u = kp·z1 + kd·z2 + u_ff`` with a
per-sample feed-forward voltage (gravity compensation, computed before the loop).
"""

from __future__ import annotations

import hashlib
import math
import pathlib
import sys

import numpy as np
from numba import njit, prange

from flexjoint_mj.fuzzy.compiled import joint_voltage, method_code
from flexjoint_mj.twin.plant_kernels import N_STATE, _VLIM, as_tuple, rk4_step

__all__ = ["KIND_T1", "KIND_IT2", "KIND_PD", "simulate_runs", "method_code"]

KIND_T1 = 0
KIND_IT2 = 1
KIND_PD = 2


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _saturate(value, limit):
    return min(max(value, -limit), limit)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _joint_voltage(kind, method, row, z1, z2, u_ff, limit, antecedents, consequents, work):
    """One joint's saturated controller voltage, V, for errors z1 (rad), z2 (rad/s)."""
    if kind == KIND_PD:
        return _saturate(row[0] * z1 + row[1] * z2 + u_ff, limit)
    size = row.shape[0]
    # The fuzzy package's own kernel: eq. 31 scaling and clipping, inference, eq. 23.
    return joint_voltage(kind == KIND_IT2, row[:size - 3], row[size - 3], row[size - 2],
                         row[size - 1], limit, z1, z2, antecedents, consequents, method, work)


@njit(cache=True, fastmath=False, error_model="numpy")
def _blank(b, first_state, first_voltage, rec_state, rec_voltage, rec_control):
    """NaN the records of run b from the given samples on (a run stopped early)."""
    for j in range(first_state, rec_state.shape[1]):
        for i in range(N_STATE):
            rec_state[b, j, i] = math.nan
    for j in range(first_voltage, rec_voltage.shape[1]):
        for i in range(2):
            rec_voltage[b, j, i] = math.nan
            rec_control[b, j, i] = math.nan


@njit(cache=True, fastmath=False, error_model="numpy")
def _run_one(b, kind, method, controllers, plant, x0, q_ref, dq_ref, disturbance, u_ff,
             delay_steps, substeps, dt, control_limit, bound, antecedents, consequents,
             sum_caps, record, mrse, failed_at, capped_at, rec_state, rec_voltage,
             rec_control):
    steps = q_ref.shape[0] - 1
    per_joint = controllers.shape[1] // 2
    p = plant[b]
    plant_limit = p[_VLIM]
    x = as_tuple(x0[b])
    fuzzy_work = np.empty((3, antecedents.shape[0]))
    # Ring buffer of measurements (q1, q2, dq1, dq2); prefilled with the initial one,
    # slot (k + 1) mod (n + 1) then always holds the sample of t_{k-n}.
    line = np.empty((delay_steps + 1, 4))
    for s in range(delay_steps + 1):
        line[s, 0], line[s, 1], line[s, 2], line[s, 3] = x[0], x[1], x[4], x[5]
    total = 0.0
    row1 = controllers[b, :per_joint]
    row2 = controllers[b, per_joint:]
    for k in range(steps + 1):
        e1 = q_ref[k, 0] - x[0]
        e2 = q_ref[k, 1] - x[1]
        total += math.sqrt(e1 * e1 + e2 * e2)
        if record:
            for i in range(N_STATE):
                rec_state[b, k, i] = x[i]
        if total > sum_caps[b]:
            # The sum only grows: the MRSE is already certain to exceed the cap.
            capped_at[b] = k
            failed_at[b] = -1
            mrse[b] = total / (steps + 1)
            if record:
                _blank(b, k + 1, k, rec_state, rec_voltage, rec_control)
            return
        if k == steps:
            break
        slot = k % (delay_steps + 1)
        line[slot, 0], line[slot, 1], line[slot, 2], line[slot, 3] = x[0], x[1], x[4], x[5]
        seen = (k + 1) % (delay_steps + 1)
        u1 = _joint_voltage(kind, method, row1, q_ref[k, 0] - line[seen, 0],
                            dq_ref[k, 0] - line[seen, 2], u_ff[k, 0], control_limit,
                            antecedents, consequents, fuzzy_work)
        u2 = _joint_voltage(kind, method, row2, q_ref[k, 1] - line[seen, 1],
                            dq_ref[k, 1] - line[seen, 3], u_ff[k, 1], control_limit,
                            antecedents, consequents, fuzzy_work)
        v1 = _saturate(u1 + disturbance[k, 0], plant_limit)
        v2 = _saturate(u2 + disturbance[k, 1], plant_limit)
        if record:
            rec_control[b, k, 0], rec_control[b, k, 1] = u1, u2
            rec_voltage[b, k, 0], rec_voltage[b, k, 1] = v1, v2
            if k == steps - 1:
                # The last sample repeats the last voltage so that all series align.
                rec_control[b, k + 1, 0], rec_control[b, k + 1, 1] = u1, u2
                rec_voltage[b, k + 1, 0], rec_voltage[b, k + 1, 1] = v1, v2
        for _ in range(substeps):
            x = rk4_step(x, v1, v2, dt, p)
        norm_sq = 0.0
        for value in x:
            norm_sq += value * value
        # As closed_loop.run: the Euclidean norm against the bound; NaN fails too.
        if not norm_sq < bound * bound:
            failed_at[b] = k + 1
            capped_at[b] = -1
            mrse[b] = math.inf
            if record:
                _blank(b, k + 1, k + 1, rec_state, rec_voltage, rec_control)
            return
    failed_at[b] = -1
    capped_at[b] = -1
    mrse[b] = total / (steps + 1)


@njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def simulate_runs(kind, method, controllers, plant, x0, q_ref, dq_ref, disturbance, u_ff,
                  delay_steps, substeps, dt, control_limit, bound, antecedents, consequents,
                  sum_caps, record, mrse, failed_at, capped_at, rec_state, rec_voltage,
                  rec_control):
    """Run the B closed loops, writing MRSE, failure steps and (optionally) the series.

    Parameters
    ----------
    kind : int
        ``KIND_T1``, ``KIND_IT2`` or ``KIND_PD``.
    method : int
        IT2 type-reduction code, :func:`flexjoint_mj.fuzzy.compiled.method_code`
        (ignored for other kinds).
    controllers : float64[B, dims]
        Per run, both joints' parameter rows side by side (contract vector layout).
    plant : float64[B, N_PARAMS]
        Per run, the plant row of :func:`~flexjoint_mj.twin.plant_kernels.pack_params`.
    x0 : float64[B, 10]
        Initial states.
    q_ref, dq_ref : float64[N + 1, 2]
        Reference angles (rad) and rates (rad/s) at the samples.
    disturbance : float64[N + 1, 2]
        Voltage added to the controller's output at each sample, V.
    u_ff : float64[N + 1, 2]
        PD feed-forward voltage at each sample, V (zeros when unused).
    delay_steps : int
        Measurement delay n, in control periods.
    substeps : int
        RK4 steps per control period.
    dt : float
        RK4 step, s.
    control_limit : float
        Controller saturation, V.
    bound : float
        Divergence bound on the state's Euclidean norm.
    antecedents : int64[R, 2]
        Rule antecedent set labels (fuzzy kinds).
    consequents : float64[R, 3]
        Rule coefficients ``(a1, a2, a0)`` (fuzzy kinds).
    sum_caps : float64[B]
        Per run, a cap on the running sum of ``sqrt(e1² + e2²)``: once the sum exceeds
        it the run stops (``inf``: never).
    record : bool
        Whether to fill the ``rec_*`` arrays.
    mrse : float64[B]
        Receives the MRSE of each run (+inf on failure).
    failed_at : int64[B]
        Receives the sample index of the first failed state, -1 if none.
    capped_at : int64[B]
        Receives the sample at which the sum passed its cap, -1 if it did not; the
        MRSE is then the lower bound ``sum / (N + 1)`` reached there.
    rec_state : float64[B, N + 1, 10]
        Receives the states (``(0, 0, 10)`` when not recording).
    rec_voltage, rec_control : float64[B, N + 1, 2]
        Receive plant and controller voltages (``(0, 0, 2)`` when not recording).
    """
    for b in prange(controllers.shape[0]):
        _run_one(b, kind, method, controllers, plant, x0, q_ref, dq_ref, disturbance, u_ff,
                 delay_steps, substeps, dt, control_limit, bound, antecedents, consequents,
                 sum_caps, record, mrse, failed_at, capped_at, rec_state, rec_voltage,
                 rec_control)


# numba keys a cached kernel on its own source file only: a change in a module whose
# functions it compiled in (the fuzzy kernels, the plant kernels) does not invalidate it
# (numba documentation, "Cache invalidation"; numba issue #1833), and the stale kernel
# would keep running the old code. The loop kernels' cache is therefore dropped whenever
# the sources they depend on change, recorded as a digest beside numba's cache files.
_DEPENDENCIES = ("flexjoint_mj.fuzzy.compiled", "flexjoint_mj.fuzzy.inference",
                 "flexjoint_mj.twin.plant_kernels")
_CACHED_WITH_DEPENDENCIES = (simulate_runs, _run_one)


def _drop_stale_cache() -> None:
    digest = hashlib.sha256()
    for name in _DEPENDENCIES:
        digest.update(pathlib.Path(sys.modules[name].__file__).read_bytes())
    wanted = digest.hexdigest()
    cache_path = getattr(getattr(simulate_runs, "_cache", None), "cache_path", None)
    if cache_path is None:
        return
    stamp = pathlib.Path(cache_path) / "loop_kernels.dependencies.sha256"
    try:
        if stamp.read_text(encoding="ascii") == wanted:
            return
    except OSError:
        pass
    for dispatcher in _CACHED_WITH_DEPENDENCIES:
        dispatcher._cache.flush()
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(wanted, encoding="ascii")
    except OSError:
        pass  # a read-only cache directory: numba does not cache there either


_drop_stale_cache()
