"""One control period of N environments in one compiled call, parallel over environments.

Each environment is one closed loop of :func:`flexjoint_mj.twin.simulate_batch` cut at
the controller: the loop kernel's sensors, delay line, disturbance placement, plant
limit and divergence test (:mod:`flexjoint_mj.twin.loop_kernels`), with the voltage
coming from outside (the action) instead of a compiled law. A call either resets an
environment (its state, sensors, delay line and figures) or steps it one period, and
writes its observation, reward and flags in place: no Python runs per environment.

The plant is a compiled *advance* (:mod:`flexjoint_mj.twin.advance`) passed as a
first-class function, the reduced model's or MuJoCo's, so one cached kernel serves both
and compiles none of them in (calling them directly compiled the kernels 2.5 times
longer, some 40 s more on a loaded machine).

Timing (sample ``k`` at ``t_k = k·T``): the observation of sample ``k`` carries the
measurement of ``t_{k-n}`` (``n`` the delay in periods; the first one while ``k < n``)
and the reference at ``t_k``. A step holds ``clip(a + d(t_k), ±limit)`` over
``[t_k, t_{k+1})``, then reads the sensors at ``t_{k+1}``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from flexjoint_mj import _kernel_cache
from flexjoint_mj.twin import advance as adv
from flexjoint_mj.twin.advance import ADVANCE_TYPE, M_STEP, N_MEMORY
from flexjoint_mj.twin.plant_kernels import _VLIM, N_STATE

__all__ = ["step_kernel", "STEP_SIGNATURE", "BLOCK_SIGNATURE", "OBSERVATION_SIZE",
           "N_FLOAT_SETTINGS", "N_INT_SETTINGS", "N_FIGURES", "N_FILTER"]

# Integer settings (ints): the delay in periods, the run's periods N, whether sensors
# are read, link and rotor angles quantised, the link speed estimated, the observation
# carries the feed-forward, the noise buffer's rows.
(I_DELAY, I_STEPS, I_SENSORS, I_LINK_COUNTS, I_MOTOR_COUNTS, I_SPEED_FILTER, I_FEEDFORWARD,
 I_NOISE_ROWS, N_INT_SETTINGS) = range(9)
# Float settings (floats): the plant advance's own first (adv.N_SETTINGS), then the
# sensors' count steps (rad) and filter α, the divergence bound on the state's norm,
# the limits on link angles (rad), link speeds (rad/s) and currents (A), and the
# reward's weights (1/rad², 1/V², 1/V²).
(F_LINK_STEP, F_MOTOR_STEP, F_ALPHA, F_BOUND, F_ANGLE_LIMIT, F_SPEED_LIMIT, F_CURRENT_LIMIT,
 F_W_ERROR, F_W_EFFORT, F_W_VARIATION) = range(adv.N_SETTINGS, adv.N_SETTINGS + 10)
N_FLOAT_SETTINGS = adv.N_SETTINGS + 10
# Running figures per environment (figures): the sum of sqrt(e1² + e2²) over the samples
# so far (eq. 22's numerator), each motor's total variation (V), the periods the plant's
# limit clipped, the largest |e| of each joint (rad), the last applied voltages (V).
(G_ERROR_SUM, G_TV1, G_TV2, G_CLIPPED, G_MAX1, G_MAX2, G_LAST1, G_LAST2, N_FIGURES) = range(9)
# Sensor memory per environment (filters): previous quantised link angles, speed estimates.
N_FILTER = 4
# Observation columns: time, link angles, rotor angles, link speeds, q_ref, dq_ref,
# ddq_ref, then (optionally) the feed-forward voltages.
OBSERVATION_SIZE = 13
O_FEEDFORWARD = 13


@intrinsic
def _borrowed(typingctx, array):
    """The same array (data, shape, strides) without a reference count of its own.

    A compiled function that takes an array and is not inlined counts a reference on it
    while it runs: an atomic add and subtract on the count the array shares with every
    view of it. Two threads doing that for the same arrays, environment after
    environment (the sensor read takes six of them per step, each parallel task all of
    them), pull the count's cache line from each other's core. A borrowed view has no
    count, so nothing is counted. It must not outlive the array it views, which the
    caller holds for the whole kernel call.
    """
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        source = make_array(array)(context, builder, value=args[0])
        view = make_array(array)(context, builder)
        populate_array(view, data=source.data, shape=source.shape, strides=source.strides,
                       itemsize=source.itemsize, meminfo=None)
        return view._getvalue()

    return array(array), codegen


@njit(cache=True, fastmath=False, error_model="numpy")
def _saturate(value, limit):
    return min(max(value, -limit), limit)


@njit(cache=True, fastmath=False, error_model="numpy")
def _quantised(angle, step):
    # As flexjoint_mj.sensors.quantise and the loop kernel: half to even.
    return step * np.rint(angle / step)


@njit(cache=True, fastmath=False, error_model="numpy")
def _read(i, k, x, noise, noise_start, filters, line, ints, floats):
    """Read the sensors at sample ``k`` of the state ``x`` into environment i's delay line.

    :class:`flexjoint_mj.sensors.SensorReader`'s arithmetic, as the loop kernel has it;
    ideal sensors push the true state. Sample 0 fills the whole line.
    """
    depth = ints[I_DELAY] + 1
    m1, m2, r1, r2, d1, d2 = x[0], x[1], x[2], x[3], x[4], x[5]
    if ints[I_SENSORS] != 0:
        if noise.shape[1] > 0:
            row = k - noise_start[i]
            m1, m2 = m1 + noise[i, row, 0], m2 + noise[i, row, 1]
            r1, r2 = r1 + noise[i, row, 2], r2 + noise[i, row, 3]
        if ints[I_LINK_COUNTS] != 0:
            m1, m2 = _quantised(m1, floats[F_LINK_STEP]), _quantised(m2, floats[F_LINK_STEP])
        if ints[I_MOTOR_COUNTS] != 0:
            r1, r2 = _quantised(r1, floats[F_MOTOR_STEP]), _quantised(r2, floats[F_MOTOR_STEP])
        if ints[I_SPEED_FILTER] != 0:
            if k == 0:
                filters[i, 0], filters[i, 1], filters[i, 2], filters[i, 3] = m1, m2, 0.0, 0.0
            alpha, period = floats[F_ALPHA], floats[adv.S_PERIOD]
            filters[i, 2] = alpha * filters[i, 2] + (1.0 - alpha) * (m1 - filters[i, 0]) / period
            filters[i, 3] = alpha * filters[i, 3] + (1.0 - alpha) * (m2 - filters[i, 1]) / period
            filters[i, 0], filters[i, 1] = m1, m2
            d1, d2 = filters[i, 2], filters[i, 3]
    first, last = (0, depth - 1) if k == 0 else (k % depth, k % depth)
    for s in range(first, last + 1):
        line[i, s, 0], line[i, s, 1], line[i, s, 2] = m1, m2, r1
        line[i, s, 3], line[i, s, 4], line[i, s, 5] = r2, d1, d2


@njit(cache=True, fastmath=False, error_model="numpy")
def _observe(i, k, line, reference, feedforward, ints, floats, obs):
    """Write environment i's observation of sample ``k`` (the delayed measurement)."""
    seen = (k + 1) % (ints[I_DELAY] + 1)
    obs[i, 0] = k * floats[adv.S_PERIOD]
    for c in range(6):
        obs[i, 1 + c] = line[i, seen, c]
    for c in range(6):
        obs[i, 7 + c] = reference[k, c]
    if ints[I_FEEDFORWARD] != 0:
        obs[i, O_FEEDFORWARD] = feedforward[k, 0]
        obs[i, O_FEEDFORWARD + 1] = feedforward[k, 1]


@njit(cache=True, fastmath=False, error_model="numpy")
def _error_figures(i, k, x, reference, figures):
    """Add sample k's tracking error of the true state ``x`` to environment i's figures."""
    e1 = reference[k, 0] - x[0]
    e2 = reference[k, 1] - x[1]
    figures[i, G_ERROR_SUM] += math.sqrt(e1 * e1 + e2 * e2)
    figures[i, G_MAX1] = max(figures[i, G_MAX1], abs(e1))
    figures[i, G_MAX2] = max(figures[i, G_MAX2], abs(e2))
    return e1, e2


@njit(cache=True, fastmath=False, error_model="numpy")
def _reset(i, memory, x0, sample, reference, feedforward, noise, noise_start, filters, line,
           figures, ints, floats, obs, reward, flags, applied, state):
    """Start environment i's episode at its initial state: memory, sensors, figures, obs."""
    for c in range(N_MEMORY):
        memory[i, c] = 0.0
    for c in range(N_STATE):
        memory[i, c] = x0[i, c]
        state[i, c] = x0[i, c]
    memory[i, M_STEP] = floats[adv.S_PERIOD]
    for c in range(N_FIGURES):
        figures[i, c] = 0.0
    sample[i] = 0
    _read(i, 0, x0[i], noise, noise_start, filters, line, ints, floats)
    _observe(i, 0, line, reference, feedforward, ints, floats, obs)
    _error_figures(i, 0, x0[i], reference, figures)
    reward[i] = 0.0
    flags[i, 0], flags[i, 1] = False, False
    applied[i, 0], applied[i, 1] = 0.0, 0.0


@njit(cache=True, fastmath=False, error_model="numpy")
def _applied(i, k, limit, action, disturbance, figures, applied):
    """The voltages environment i's plant holds over period k, and their change, V.

    ``clip(a + d(t_k), ±limit)``, as the loop kernel places the disturbance; the clip,
    the total variation and the last voltages enter the figures.
    """
    w1 = action[i, 0] + disturbance[k, 0]
    w2 = action[i, 1] + disturbance[k, 1]
    v1, v2 = _saturate(w1, limit), _saturate(w2, limit)
    if v1 != w1 or v2 != w2:
        figures[i, G_CLIPPED] += 1.0
    change1, change2 = 0.0, 0.0
    if k > 0:
        change1, change2 = v1 - figures[i, G_LAST1], v2 - figures[i, G_LAST2]
        figures[i, G_TV1] += abs(change1)
        figures[i, G_TV2] += abs(change2)
    figures[i, G_LAST1], figures[i, G_LAST2] = v1, v2
    applied[i, 0], applied[i, 1] = v1, v2
    return v1, v2, change1, change2


@njit(cache=True, fastmath=False, error_model="numpy")
def _diverged(x, norm_sq, floats):
    """Whether the state ``x`` (its squared norm ``norm_sq``) is past a termination limit."""
    bound = floats[F_BOUND]
    angle, speed, current = floats[F_ANGLE_LIMIT], floats[F_SPEED_LIMIT], floats[F_CURRENT_LIMIT]
    # NaN fails every comparison, so `not (... < ...)` also catches a non-finite state.
    return not (norm_sq < bound * bound and abs(x[0]) < angle and abs(x[1]) < angle
                and abs(x[4]) < speed and abs(x[5]) < speed and abs(x[8]) < current
                and abs(x[9]) < current)


@njit(cache=True, fastmath=False, error_model="numpy")
def _block(first, last, thread, advance, memory, x0, plants, handles, models, work_shape,
           sample, reset, action, disturbance, reference, feedforward, noise, noise_start,
           filters, line, figures, ints, floats, obs, reward, flags, applied, state):
    """Reset or step environments ``first .. last - 1`` (see :func:`step_envs`).

    Each environment's plant memory, plant row and handle are copied into arrays of this
    call: views of the shared arrays would count references on them atomically, which two
    threads stepping neighbouring environments contend for.
    """
    steps = ints[I_STEPS]
    x = np.empty(N_MEMORY)
    p = np.empty(plants.shape[1])
    settings = np.empty(adv.N_SETTINGS)
    for c in range(adv.N_SETTINGS):
        settings[c] = floats[c]
    handle = np.empty(handles.shape[2], dtype=np.intp)
    loaded = -1  # the model whose handle is in `handle`
    work = np.empty((work_shape[0], work_shape[1]))
    angle = floats[F_ANGLE_LIMIT]
    for i in range(first, last):
        if reset[i]:
            _reset(i, memory, x0, sample, reference, feedforward, noise, noise_start, filters,
                   line, figures, ints, floats, obs, reward, flags, applied, state)
            continue
        k = sample[i]
        if k >= steps or flags[i, 0]:
            continue  # an episode that has ended stays as it is until it is reset
        for c in range(plants.shape[1]):
            p[c] = plants[i, c]
        if models[i] != loaded:
            loaded = models[i]
            for c in range(handles.shape[2]):
                handle[c] = handles[thread, loaded, c]
        v1, v2, change1, change2 = _applied(i, k, p[_VLIM], action, disturbance, figures,
                                            applied)
        for c in range(N_MEMORY):
            x[c] = memory[i, c]
        advance(x, v1, v2, p, settings, handle, work)
        for c in range(N_MEMORY):
            memory[i, c] = x[c]
        for c in range(N_STATE):
            state[i, c] = x[c]
        k += 1
        sample[i] = k
        norm_sq = 0.0
        for c in range(N_STATE):
            norm_sq += x[c] * x[c]
        diverged = _diverged(x, norm_sq, floats)
        if math.isfinite(norm_sq):
            e1, e2 = _error_figures(i, k, x, reference, figures)
            _read(i, k, x, noise, noise_start, filters, line, ints, floats)
            _observe(i, k, line, reference, feedforward, ints, floats, obs)
        else:
            # A non-finite state leaves the last (finite) observation as it was; its error
            # counts as the angle limit on both joints, the MRSE as infinite.
            e1, e2 = angle, angle
            figures[i, G_ERROR_SUM] = math.inf
        reward[i] = -(floats[F_W_ERROR] * (e1 * e1 + e2 * e2)
                      + floats[F_W_EFFORT] * (v1 * v1 + v2 * v2)
                      + floats[F_W_VARIATION] * (change1 * change1 + change2 * change2))
        flags[i, 0] = diverged
        flags[i, 1] = (not diverged) and k >= steps


_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_F3 = types.float64[:, :, ::1]
_I1 = types.int64[::1]
_B1 = types.boolean[::1]
_B2 = types.boolean[:, ::1]
STEP_SIGNATURE = types.void(
    ADVANCE_TYPE, _F2, _F2, _F2, types.intp[:, :, ::1], _I1, _I1,  # advance .. work_shape
    _I1, _B1, _F2,  # sample, reset, action
    _F2, _F2, _F2,  # disturbance, reference, feedforward
    _F3, _I1, _F2, _F3, _F2,  # noise, noise_start, filters, line, figures
    _I1, _F1,  # ints, floats
    _F2, _F1, _B2, _F2, _F2)  # obs, reward, flags, applied, state
"""The kernels' one signature (the advance travels as a typed function pointer)."""


BLOCK = 32
"""Environments per parallel task: enough to spread the copies' set-up, few enough to
balance two threads over a batch whose environments differ in work."""


@njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def step_envs(advance, memory, x0, plants, handles, models, work_shape, sample, reset, action,
              disturbance, reference, feedforward, noise, noise_start, filters, line, figures,
              ints, floats, obs, reward, flags, applied, state):
    """Reset (where ``reset``) or step every environment one period, in parallel.

    Parameters
    ----------
    advance : first-class function of :data:`~flexjoint_mj.twin.advance.ADVANCE_SIGNATURE`
        The plant: integrates one control period.
    memory : float64[N, N_MEMORY]
        Each environment's plant memory (the state first).
    x0 : float64[N, 10]
        Each environment's initial state, read on reset.
    plants : float64[N, N_PARAMS]
        Each environment's plant row (:func:`~flexjoint_mj.twin.plant_kernels.pack_params`).
    handles : intp[T, M, K]
        The advance's handle per worker thread and distinct plant (``K = 0``: the twin).
    models : int64[N]
        Each environment's plant index into the second axis of ``handles``.
    work_shape : int64[2]
        The advance's scratch shape.
    sample : int64[N]
        Each environment's current sample ``k``; advanced in place.
    reset : bool[N]
        Which environments to reset instead of stepping.
    action : float64[N, 2]
        The voltages asked for, V (the plant clips them after the disturbance).
    disturbance, reference, feedforward : float64[N + 1, 2], [N + 1, 6], [N + 1, 2]
        Per sample: the disturbance (V); ``q_ref, dq_ref, ddq_ref``; the nominal
        feed-forward (V).
    noise : float64[N, R, 4]
        Each environment's sensor noise for samples ``noise_start .. noise_start + R``
        (rad; ``R = 0`` without noise).
    noise_start : int64[N]
        The sample of each noise buffer's first row.
    filters : float64[N, 4]
        The speed filter's memory.
    line : float64[N, n + 1, 6]
        The delay line of readings ``(q1, q2, qm1, qm2, dq1, dq2)``.
    figures : float64[N, N_FIGURES]
        Running figures (``G_*``).
    ints, floats : int64[N_INT_SETTINGS], float64[N_FLOAT_SETTINGS]
        Settings (``I_*``, ``F_*``).
    obs : float64[N, D]
        Receives the observations.
    reward : float64[N]
        Receives the rewards (0 on reset).
    flags : bool[N, 2]
        Receives terminated and truncated (False on reset).
    applied : float64[N, 2]
        Receives the voltage applied over the period, V (0 on reset).
    state : float64[N, 10]
        Receives the state after the period (the memory's first entries, contiguous).
    """
    count = memory.shape[0]
    # The threads share these arrays: borrowed views count no references on them.
    memory, x0, plants = _borrowed(memory), _borrowed(x0), _borrowed(plants)
    handles, models, work_shape = _borrowed(handles), _borrowed(models), _borrowed(work_shape)
    sample, reset, action = _borrowed(sample), _borrowed(reset), _borrowed(action)
    disturbance, reference = _borrowed(disturbance), _borrowed(reference)
    feedforward, noise, noise_start = (_borrowed(feedforward), _borrowed(noise),
                                       _borrowed(noise_start))
    filters, line, figures = _borrowed(filters), _borrowed(line), _borrowed(figures)
    ints, floats, obs = _borrowed(ints), _borrowed(floats), _borrowed(obs)
    reward, flags = _borrowed(reward), _borrowed(flags)
    applied, state = _borrowed(applied), _borrowed(state)
    for block in prange((count + BLOCK - 1) // BLOCK):
        _block(np.int64(block * BLOCK), np.int64(min(count, (block + 1) * BLOCK)),
               np.int64(numba.get_thread_id()), advance,
               memory, x0, plants, handles, models, work_shape, sample, reset, action,
               disturbance, reference, feedforward, noise, noise_start, filters, line, figures,
               ints, floats, obs, reward, flags, applied, state)


BLOCK_SIGNATURE = types.void(types.int64, types.int64, types.int64, *STEP_SIGNATURE.args)
"""The signature of :func:`_block`: the first and past-the-last environment and the
thread, then :data:`STEP_SIGNATURE`'s."""

_compiled: set = set()


def step_kernel(parallel: bool):
    """Return the step of N environments, ``kernel(*arguments of step_envs)``.

    Parallel: :func:`step_envs`. Serial (the single environment, where waking the thread
    pool costs more than the step): :func:`_block` over all environments in the caller's
    thread, the very function each parallel task runs, compiled once for both. Compiled
    (or loaded from numba's cache) on first use, not on import, and only what is asked
    for; further compilation is then disabled, so that each plant's advance converts to
    the function type instead of specialising the kernel.
    """
    if not _compiled:
        _kernel_cache.drop_stale((_block, step_envs, _reset, _applied, _diverged),
                                 ("flexjoint_mj.twin.advance", "flexjoint_mj.twin.plant_kernels"),
                                 "gym_kernels.dependencies.sha256")
    if _block not in _compiled:
        _block.compile(BLOCK_SIGNATURE)
        _compiled.add(_block)
    if not parallel:
        return _serial
    if step_envs not in _compiled:
        step_envs.compile(STEP_SIGNATURE)
        step_envs.disable_compile()
        _compiled.add(step_envs)
    return step_envs


def _serial(advance, memory, *arguments) -> None:
    _block(0, memory.shape[0], 0, advance, memory, *arguments)
