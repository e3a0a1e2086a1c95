"""Compiled scalar kernels of the fuzzy systems (numba), for per-step control loops.

The numpy functions of :mod:`.inference` pay a few microseconds per array
operation, which dominates when one step evaluates two tiny systems; these
kernels evaluate one system from its parameter row in well under a microsecond.
They compute the same numbers as the numpy path (same clipping, same log-form
firing relative to the strongest rule, same reducers), equal to it within 1e-12.

All are plain ``@njit(cache=True, error_model="numpy")`` functions without heap
allocation, so other compiled code (the batched closed-loop twin) can call them
in its inner loop. The numpy error model drops Python's zero-division checks: the
parameters are validated where they are built, and the kernels guard their own
denominators. The helpers and the single-evaluation kernels are inlined into their
callers (``inline="always"``, numba's IR inlining: the same operations, so the same
numbers), the KM iteration apart (the swarm evaluates KM by the exact reducer, and
inlining it would triple the compilation): each call between compiled functions
passes and reference-counts its arrays, which inside the twin's loop cost about as
much as the evaluation (a joint of the shipped set-point IT2: 340 ns per call
before, 180 ns inlined). Arguments, in order:

``mf``
    float64 ``(12,)`` (type 1) or ``(18,)`` (type 2): one row in the contract's
    layout, already validated (``check_vector``); not checked here.
``x1, x2``
    float: the normalised inputs; clipped to [-1, 1] inside. A NaN gives NaN.
``antecedents, consequents``
    ``RuleBase.antecedent_array`` (int64 ``(rules, 2)``) and
    ``RuleBase.consequent_array`` (float64 ``(rules, 3)``).
``method``
    int reducer code, :data:`METHOD_CODES` (``"km"`` 0, ``"ekm"`` 1,
    ``"eiasc"`` 2, ``"exact"`` 3, ``"nie-tan"`` 4).
``work``
    float64 ``(3, rules)`` C-contiguous scratch, overwritten: consequents and
    lower/upper firing of the rules. Allocate it once per thread, outside the
    loop (:func:`work_buffer`).

Kernels:

- ``t1_eval(mf, x1, x2, antecedents, consequents) -> y``
- ``it2_interval_eval(mf, x1, x2, antecedents, consequents, method, work) -> (yl, yr)``
  (``method`` 0-3; ``"nie-tan"`` gives no interval and returns ``(y, y)``)
- ``it2_eval(mf, x1, x2, antecedents, consequents, method, work) -> y``
- ``joint_voltage(it2, mf, k1, k2, k0, voltage_limit, z1, z2, antecedents,
  consequents, method, work) -> u``: one joint controller, eq. 31 and 23,
  ``u = clip(k0 * y(clip(k1*z1), clip(k2*z2)), -limit, limit)`` in volts for
  ``z1`` in rad and ``z2`` in rad/s; ``it2`` is a bool.
- ``joint_voltage_memo(..., work, memo) -> u``: the same, returning the last output
  again where the clipped inputs repeat exactly (``memo``: ``MEMO_SIZE`` floats of
  the caller's, zero at first; the twin's fuzzy laws keep it in their joint state).
- ``controller_voltages(it2, params, scales, voltage_limit, q_ref, dq_ref, q, dq,
  antecedents, consequents, method, work, out)``: both joints, ``params`` ``(2, 12|18)``,
  ``scales`` ``(2, 3)`` = per joint ``(k1, k2, k0)``, the four state arrays ``(2,)``,
  writes ``out`` ``(2,)`` in volts.
- ``t1_eval_many`` / ``it2_interval_eval_many`` / ``it2_eval_many``: the same over
  rows ``mf (n, size)``, ``x1, x2 (n,)``, writing ``out`` arrays ``(n,)``.
- ``t1_eval_many_parallel(mf, x1, x2, antecedents, consequents, out)`` and
  ``it2_eval_many_parallel(mf, x1, x2, antecedents, consequents, method, out)``:
  the rows split over numba's threads (``numba.set_num_threads``), one scratch
  buffer per thread allocated on entry (the type-2 one is a Python function
  around a compiled loop).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from flexjoint_mj.fuzzy.inference import FIRING_TINY
from flexjoint_mj.fuzzy.type_reduction import TYPE_REDUCERS

__all__ = [
    "METHOD_CODES",
    "method_code",
    "work_buffer",
    "t1_eval",
    "it2_interval_eval",
    "it2_eval",
    "joint_voltage",
    "joint_voltage_memo",
    "MEMO_SIZE",
    "controller_voltages",
    "t1_eval_many",
    "it2_interval_eval_many",
    "it2_eval_many",
    "t1_eval_many_parallel",
    "it2_eval_many_parallel",
]

METHOD_CODES = {name: code for code, name in enumerate(TYPE_REDUCERS)}
_KM = METHOD_CODES["km"]
_EKM = METHOD_CODES["ekm"]
_EIASC = METHOD_CODES["eiasc"]
_EXACT = METHOD_CODES["exact"]
_NIE_TAN = METHOD_CODES["nie-tan"]
_TINY = FIRING_TINY
# exp(log) of any log below this is below _TINY (by a factor e at least), so zero.
_LOG_TINY = math.log(FIRING_TINY) - 1.0
# Wu and Mendel (2009), EKM: first switch points at round(M/2.4) and round(M/1.7).
_EKM_LEFT = 2.4
_EKM_RIGHT = 1.7
MEMO_SIZE = 4  # joint_voltage_memo's memo: flag, x1, x2, y


def method_code(type_reduction: str) -> int:
    """Return the kernel code of a reducer name (``ValueError`` for an unknown one)."""
    try:
        return METHOD_CODES[type_reduction]
    except (KeyError, TypeError):
        raise ValueError(
            f"type_reduction = {type_reduction!r}: unknown type reducer; use one of "
            f"{', '.join(repr(name) for name in METHOD_CODES)}"
        ) from None


def work_buffer(rules: int) -> np.ndarray:
    """Return a scratch array for the type-2 kernels of a rule base of ``rules`` rules."""
    return np.empty((3, rules))


@njit(cache=True, error_model="numpy", inline="always")
def _clip(value, limit):
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value


@njit(cache=True, error_model="numpy", inline="always")
def _relative(log):
    """Firing relative to the strongest rule; subnormal values count as zero.

    A log-firing below :data:`_LOG_TINY` would give zero anyway; it skips the
    exponential, whose underflow path costs 2-6 times a normal one (narrow
    membership functions put most rules there).
    """
    if log < _LOG_TINY:
        return 0.0
    firing = math.exp(log)
    return firing if firing >= _TINY else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _square(distance, sigma):
    scaled = distance / sigma
    return scaled * scaled


@njit(cache=True, error_model="numpy", inline="always")
def _grades(mf, x1, x2, stride, width):
    """The six squared standardised distances ((x - m) / sigma)**2, x1's N Z P then x2's.

    ``stride`` is 2 (type 1) or 3 (type 2); ``width`` selects sigma (1) or, for
    type 2, sigma_lower (1) and sigma_upper (2).
    """
    half = 3 * stride
    return (_square(x1 - mf[0], mf[width]),
            _square(x1 - mf[stride], mf[stride + width]),
            _square(x1 - mf[2 * stride], mf[2 * stride + width]),
            _square(x2 - mf[half], mf[half + width]),
            _square(x2 - mf[half + stride], mf[half + stride + width]),
            _square(x2 - mf[half + 2 * stride], mf[half + 2 * stride + width]))


@njit(cache=True, error_model="numpy", inline="always")
def t1_eval(mf, x1, x2, antecedents, consequents):
    """Type-1 TSK output at one input pair (see the module docstring)."""
    if x1 != x1 or x2 != x2:
        return math.nan
    x1 = _clip(x1, 1.0)
    x2 = _clip(x2, 1.0)
    grades = _grades(mf, x1, x2, 2, 1)
    rules = antecedents.shape[0]
    strongest = -math.inf
    for r in range(rules):
        # Product t-norm in log form (eq. 13-14): -(d_a**2 + d_b**2) / 2.
        log = -0.5 * grades[antecedents[r, 0]] + -0.5 * grades[3 + antecedents[r, 1]]
        strongest = max(strongest, log)
    num = 0.0
    den = 0.0
    for r in range(rules):
        log = -0.5 * grades[antecedents[r, 0]] + -0.5 * grades[3 + antecedents[r, 1]]
        firing = _relative(log - strongest)
        y = consequents[r, 0] * x1 + consequents[r, 1] * x2 + consequents[r, 2]
        num += firing * y
        den += firing
    return num / den


@njit(cache=True, error_model="numpy", inline="always")
def _it2_table(mf, x1, x2, antecedents, consequents, work):
    """Fill work with consequents and relative firing intervals, in rule order."""
    lower = _grades(mf, x1, x2, 3, 1)
    upper = _grades(mf, x1, x2, 3, 2)
    rules = antecedents.shape[0]
    strongest = -math.inf
    for r in range(rules):
        a = antecedents[r, 0]
        b = 3 + antecedents[r, 1]
        work[1, r] = -0.5 * lower[a] + -0.5 * lower[b]
        work[2, r] = -0.5 * upper[a] + -0.5 * upper[b]
        strongest = max(strongest, work[2, r])
        work[0, r] = consequents[r, 0] * x1 + consequents[r, 1] * x2 + consequents[r, 2]
    for r in range(rules):
        work[1, r] = _relative(work[1, r] - strongest)
        work[2, r] = _relative(work[2, r] - strongest)


@njit(cache=True, error_model="numpy", inline="always")
def _sort_table(work, rules):
    """Stable insertion sort of the table's columns by consequent (rules <= a dozen)."""
    for i in range(1, rules):
        y = work[0, i]
        lower = work[1, i]
        upper = work[2, i]
        j = i - 1
        while j >= 0 and work[0, j] > y:
            work[0, j + 1] = work[0, j]
            work[1, j + 1] = work[1, j]
            work[2, j + 1] = work[2, j]
            j -= 1
        work[0, j + 1] = y
        work[1, j + 1] = lower
        work[2, j + 1] = upper


@njit(cache=True, error_model="numpy", inline="always")
def _base(work, rules):
    num = 0.0
    den = 0.0
    for r in range(rules):
        num += work[1, r] * work[0, r]
        den += work[1, r]
    return num, den


@njit(cache=True, error_model="numpy", inline="always")
def _exact(work, rules):
    """Every switch point of the sorted table; min for yl, max for yr."""
    base_num, base_den = _base(work, rules)
    left = math.inf
    right = -math.inf
    num = 0.0
    den = 0.0
    for k in range(rules):
        spread = work[2, k] - work[1, k]
        num += spread * work[0, k]
        den += spread
        if base_den + den > 0.0:
            left = min(left, (base_num + num) / (base_den + den))
    num = 0.0
    den = 0.0
    for k in range(rules - 1, -1, -1):
        spread = work[2, k] - work[1, k]
        num += spread * work[0, k]
        den += spread
        if base_den + den > 0.0:
            right = max(right, (base_num + num) / (base_den + den))
    return left, right


@njit(cache=True, error_model="numpy", inline="always")
def _eiasc(work, rules):
    """Wu and Nie's EIASC on the sorted table, with its early stop."""
    base_num, base_den = _base(work, rules)
    num = base_num
    den = base_den
    left = math.nan
    for c in range(1, rules + 1):
        spread = work[2, c - 1] - work[1, c - 1]
        num += spread * work[0, c - 1]
        den += spread
        left = num / den if den > 0.0 else math.nan
        if c == rules or left <= work[0, c]:
            break
    num = base_num
    den = base_den
    right = math.nan
    for c in range(1, rules + 1):
        k = rules - c
        spread = work[2, k] - work[1, k]
        num += spread * work[0, k]
        den += spread
        right = num / den if den > 0.0 else math.nan
        if c == rules or right >= work[0, k - 1]:
            break
    return left, right


@njit(cache=True, error_model="numpy")
def _weight(work, r, sign, masked, reference, offset, mode, split):
    """Weight of rule r: the KM mask's if ``masked``, else the first weighting.

    The mask gives the upper firing where ``sign*y - reference <= offset``. First
    weightings: mode 0 the mid firing (KM), mode 1 EKM's upper firing on sorted
    rules below ``split`` (yl) or from ``split`` on (yr), mode 2 all upper.
    """
    if masked:
        upper = sign * work[0, r] - reference <= offset
    elif mode == 0:
        return 0.5 * (work[1, r] + work[2, r])
    elif mode == 1:
        upper = (r < split) if sign > 0.0 else (r >= split)
    else:
        upper = True
    return work[2, r] if upper else work[1, r]


@njit(cache=True, error_model="numpy")
def _karnik_mendel(work, rules, sign, mode, split):
    """KM iterations for yl (sign 1) or -yr (sign -1), as the numpy path's.

    The estimate is kept as an offset from the consequent of the most heavily
    weighted rule, so a dominant rule is compared through the sign of a small
    offset rather than through a sum rounded onto its own consequent.
    """
    if mode == 1:
        den = 0.0
        for r in range(rules):
            den += _weight(work, r, sign, False, 0.0, 0.0, 1, split)
        if not den > 0.0:
            mode = 2  # EKM's first switch point fires nothing: start from all-upper
    masked = False
    mask_reference = 0.0
    mask_offset = 0.0
    reference = 0.0
    offset = 0.0
    for _ in range(rules + 2):
        heaviest = -1.0
        for r in range(rules):
            weight = _weight(work, r, sign, masked, mask_reference, mask_offset, mode, split)
            if weight > heaviest:
                heaviest = weight
                reference = sign * work[0, r]
        num = 0.0
        den = 0.0
        for r in range(rules):
            weight = _weight(work, r, sign, masked, mask_reference, mask_offset, mode, split)
            num += weight * (sign * work[0, r] - reference)
            den += weight
        offset = num / den
        if masked:
            same = True
            for r in range(rules):
                value = sign * work[0, r]
                if (value - reference <= offset) != (value - mask_reference <= mask_offset):
                    same = False
                    break
            if same:
                break
        masked = True
        mask_reference = reference
        mask_offset = offset
    return sign * (reference + offset)


@njit(cache=True, error_model="numpy", inline="always")
def _nie_tan(work, rules):
    num = 0.0
    den = 0.0
    for r in range(rules):
        weight = work[1, r] + work[2, r]
        num += weight * work[0, r]
        den += weight
    return num / den


@njit(cache=True, error_model="numpy", inline="always")
def it2_interval_eval(mf, x1, x2, antecedents, consequents, method, work):
    """Type-reduced interval ``(yl, yr)`` at one input pair (module docstring)."""
    left, right = _interval(mf, x1, x2, antecedents, consequents, method, work)
    # As in the numpy path: ends that cross by rounding are put in order.
    if right < left:
        return right, left
    return left, right


@njit(cache=True, error_model="numpy", inline="always")
def _interval(mf, x1, x2, antecedents, consequents, method, work):
    if x1 != x1 or x2 != x2:
        return math.nan, math.nan
    x1 = _clip(x1, 1.0)
    x2 = _clip(x2, 1.0)
    rules = antecedents.shape[0]
    _it2_table(mf, x1, x2, antecedents, consequents, work)
    if method == _KM:
        return (_karnik_mendel(work, rules, 1.0, 0, 0),
                _karnik_mendel(work, rules, -1.0, 0, 0))
    if method == _NIE_TAN:
        y = _nie_tan(work, rules)
        return y, y
    _sort_table(work, rules)
    if method == _EKM:
        # Wu and Mendel's first switch points: round(M/2.4) and round(M/1.7).
        return (_karnik_mendel(work, rules, 1.0, 1, int(round(rules / _EKM_LEFT))),
                _karnik_mendel(work, rules, -1.0, 1, int(round(rules / _EKM_RIGHT))))
    if method == _EIASC:
        return _eiasc(work, rules)
    return _exact(work, rules)


@njit(cache=True, error_model="numpy", inline="always")
def it2_eval(mf, x1, x2, antecedents, consequents, method, work):
    """Crisp type-2 output ``(yl + yr) / 2`` (Nie-Tan's for method 4) at one input pair."""
    left, right = it2_interval_eval(mf, x1, x2, antecedents, consequents, method, work)
    if method == _NIE_TAN:
        return left
    return 0.5 * (left + right)


@njit(cache=True, error_model="numpy", inline="always")
def _output(it2, mf, x1, x2, antecedents, consequents, method, work):
    if it2:
        return it2_eval(mf, x1, x2, antecedents, consequents, method, work)
    return t1_eval(mf, x1, x2, antecedents, consequents)


@njit(cache=True, error_model="numpy", inline="always")
def joint_voltage(it2, mf, k1, k2, k0, voltage_limit, z1, z2, antecedents, consequents,
                  method, work):
    """One joint's saturated voltage for errors z1 (rad) and z2 (rad/s), eq. 31 and 23."""
    x1 = _clip(k1 * z1, 1.0)
    x2 = _clip(k2 * z2, 1.0)
    return _clip(k0 * _output(it2, mf, x1, x2, antecedents, consequents, method, work),
                 voltage_limit)


@njit(cache=True, error_model="numpy", inline="always")
def _same(a, b):
    """True where a and b are the same float, the sign of a zero included (NaN never)."""
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


@njit(cache=True, error_model="numpy", inline="always")
def joint_voltage_memo(it2, mf, k1, k2, k0, voltage_limit, z1, z2, antecedents, consequents,
                       method, work, memo):
    """:func:`joint_voltage`, reusing the last output where the clipped inputs repeat.

    ``memo`` ``(MEMO_SIZE,)``, zeros before the first call: a flag (1 once set), the
    last ``(x1, x2)`` and their output ``y``. Inputs clipped at +-1 repeat for as long
    as an error stays large (13-19 % of the evaluations of random and of near-tuned
    set-point controllers), and the same inputs give the same number: skipping the
    inference changes nothing.
    """
    x1 = _clip(k1 * z1, 1.0)
    x2 = _clip(k2 * z2, 1.0)
    if not (memo[0] == 1.0 and _same(x1, memo[1]) and _same(x2, memo[2])):
        memo[3] = _output(it2, mf, x1, x2, antecedents, consequents, method, work)
        memo[0], memo[1], memo[2] = 1.0, x1, x2
    return _clip(k0 * memo[3], voltage_limit)


@njit(cache=True, error_model="numpy")
def controller_voltages(it2, params, scales, voltage_limit, q_ref, dq_ref, q, dq,
                        antecedents, consequents, method, work, out):
    """Both joints' voltages into ``out`` (z1 = q_ref - q, z2 = dq_ref - dq, eq. 32-33)."""
    for j in range(2):
        out[j] = joint_voltage(it2, params[j], scales[j, 0], scales[j, 1], scales[j, 2],
                               voltage_limit, q_ref[j] - q[j], dq_ref[j] - dq[j],
                               antecedents, consequents, method, work)


@njit(cache=True, error_model="numpy")
def t1_eval_many(mf, x1, x2, antecedents, consequents, out):
    """:func:`t1_eval` over rows: ``mf (n, 12)``, ``x1, x2, out (n,)``."""
    for i in range(mf.shape[0]):
        out[i] = t1_eval(mf[i], x1[i], x2[i], antecedents, consequents)


@njit(cache=True, error_model="numpy")
def it2_interval_eval_many(mf, x1, x2, antecedents, consequents, method, work,
                           out_left, out_right):
    """:func:`it2_interval_eval` over rows: ``mf (n, 18)``, ``x1, x2, out_* (n,)``."""
    for i in range(mf.shape[0]):
        out_left[i], out_right[i] = it2_interval_eval(
            mf[i], x1[i], x2[i], antecedents, consequents, method, work)


@njit(cache=True, error_model="numpy")
def it2_eval_many(mf, x1, x2, antecedents, consequents, method, work, out):
    """:func:`it2_eval` over rows: ``mf (n, 18)``, ``x1, x2, out (n,)``."""
    for i in range(mf.shape[0]):
        out[i] = it2_eval(mf[i], x1[i], x2[i], antecedents, consequents, method, work)


@njit(cache=True, error_model="numpy", parallel=True)
def t1_eval_many_parallel(mf, x1, x2, antecedents, consequents, out):
    """:func:`t1_eval` over rows, split over numba's threads."""
    for i in prange(mf.shape[0]):
        out[i] = t1_eval(mf[i], x1[i], x2[i], antecedents, consequents)


def it2_eval_many_parallel(mf, x1, x2, antecedents, consequents, method, out):
    """:func:`it2_eval` over rows, split over numba's threads (a scratch buffer each).

    A Python function (it reads the thread count) around a compiled loop; from
    compiled code, loop over :func:`it2_eval` yourself.
    """
    _it2_eval_chunks(mf, x1, x2, antecedents, consequents, method, numba.get_num_threads(),
                     out)


@njit(cache=True, error_model="numpy", parallel=True)
def _it2_eval_chunks(mf, x1, x2, antecedents, consequents, method, chunks, out):
    rows = mf.shape[0]
    size = (rows + chunks - 1) // chunks
    for chunk in prange(chunks):
        work = np.empty((3, antecedents.shape[0]))
        for i in range(chunk * size, min(rows, (chunk + 1) * size)):
            out[i] = it2_eval(mf[i], x1[i], x2[i], antecedents, consequents, method, work)
