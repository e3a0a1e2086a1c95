"""The observer-based feedback of :mod:`flexjoint_mj.observer`, compiled for the twin's loop.

The same arithmetic as :class:`flexjoint_mj.observer.ObserverRun` for one run, in the
same order of operations up to the summation order of the matrix products (the loops
agree to rounding). The kernel passes:

``matrices`` float64 ``(14, 20)``
    ``[A | B | M]``: the error model over one period, its voltage input and the
    steady-state gain of the filtered estimate (:class:`~flexjoint_mj.observer.ObserverDesign`).
``planned`` float64 ``(N + 1, 12)``
    Per sample the planned state (10) and the controllers' own feed-forward (2, V).
``feedback`` float64 ``(2, 16)``
    This run's state (14) and integral (2) gains per joint.
``memory`` float64 ``(N_OBSERVER_MEMORY,)``
    This run's estimate of the last sample seen, the estimate carried to ``t_k``, the
    link errors' integral, that sample's index and whether the last command saturated
    (``O_*`` offsets), zeroed by :func:`start_observer`.
``deviations`` float64 ``(N + 1, 2)``
    The deviations of the commanded voltage from the feed-forward, by period.
"""

from __future__ import annotations

from numba import njit

__all__ = ["N_OBSERVER_MEMORY", "start_observer", "observer_feedback", "observer_command"]

_N = 14  # the estimate's size (flexjoint_mj.observer.N_ESTIMATE)
_B, _M = 14, 16  # column offsets of B and M in the matrices
(O_FILTERED, O_CURRENT, O_SCRATCH, O_INTEGRAL, O_SAMPLE, O_SATURATED,
 N_OBSERVER_MEMORY) = 0, 14, 28, 42, 44, 45, 46


@njit(cache=True, fastmath=False, error_model="numpy")
def start_observer(memory):
    """Zero a run's observer memory: no sample seen yet."""
    for i in range(memory.shape[0]):
        memory[i] = 0.0
    memory[O_SAMPLE] = -1.0


@njit(cache=True, fastmath=False, error_model="numpy")
def _propagate(matrices, memory, source, target, d1, d2):
    """``target = A source + B d`` (offsets into ``memory``), through the scratch."""
    for i in range(_N):
        total = 0.0
        for j in range(_N):
            total += matrices[i, j] * memory[source + j]
        memory[O_SCRATCH + i] = total + (matrices[i, _B] * d1 + matrices[i, _B + 1] * d2)
    for i in range(_N):
        memory[target + i] = memory[O_SCRATCH + i]


@njit(cache=True, fastmath=False, error_model="numpy")
def observer_feedback(matrices, planned, feedback, memory, deviations, k, delay, period,
                      m1, m2, r1, r2):
    """Take the angles seen at ``t_k`` (link m1, m2, rotor r1, r2, rad); return the feedback.

    Returns ``(u1, u2, q1, q2, dq1, dq2)``: the feedback voltages (V) and the observed link
    angles and speeds at ``t_k``.
    """
    sample = k - delay if k > delay else 0
    if sample > memory[O_SAMPLE]:
        if sample > 0:
            _propagate(matrices, memory, O_FILTERED, O_FILTERED,
                       deviations[sample - 1, 0], deviations[sample - 1, 1])
        i1 = m1 - planned[sample, 0] - memory[O_FILTERED + 0]
        i2 = m2 - planned[sample, 1] - memory[O_FILTERED + 1]
        i3 = r1 - planned[sample, 2] - memory[O_FILTERED + 2]
        i4 = r2 - planned[sample, 3] - memory[O_FILTERED + 3]
        for i in range(_N):
            memory[O_FILTERED + i] += (matrices[i, _M] * i1 + matrices[i, _M + 1] * i2
                                       + matrices[i, _M + 2] * i3 + matrices[i, _M + 3] * i4)
        memory[O_SAMPLE] = sample
        if memory[O_SATURATED] == 0.0:
            memory[O_INTEGRAL] += period * (planned[sample, 0] - m1)
            memory[O_INTEGRAL + 1] += period * (planned[sample, 1] - m2)
    for i in range(_N):
        memory[O_CURRENT + i] = memory[O_FILTERED + i]
    for i in range(int(memory[O_SAMPLE]), k):
        _propagate(matrices, memory, O_CURRENT, O_CURRENT, deviations[i, 0], deviations[i, 1])
    u1, u2 = 0.0, 0.0
    for i in range(_N):
        u1 += feedback[0, i] * memory[O_CURRENT + i]
        u2 += feedback[1, i] * memory[O_CURRENT + i]
    u1 = -(u1 + (feedback[0, _N] * memory[O_INTEGRAL]
                 + feedback[0, _N + 1] * memory[O_INTEGRAL + 1]))
    u2 = -(u2 + (feedback[1, _N] * memory[O_INTEGRAL]
                 + feedback[1, _N + 1] * memory[O_INTEGRAL + 1]))
    return (u1, u2, memory[O_CURRENT] + planned[k, 0], memory[O_CURRENT + 1] + planned[k, 1],
            memory[O_CURRENT + 4] + planned[k, 4], memory[O_CURRENT + 5] + planned[k, 5])


@njit(cache=True, fastmath=False, error_model="numpy")
def observer_command(planned, memory, deviations, k, limit, total1, total2):
    """Keep the voltage commanded over period ``k`` (controller + feed-forward, V)."""
    held1 = min(max(total1, -limit), limit)
    held2 = min(max(total2, -limit), limit)
    memory[O_SATURATED] = 1.0 if (held1 != total1 or held2 != total2) else 0.0
    deviations[k, 0] = held1 - planned[k, 10]
    deviations[k, 1] = held2 - planned[k, 11]
