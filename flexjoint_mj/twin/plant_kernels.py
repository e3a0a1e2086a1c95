"""Compiled reduced flexible-joint model: state derivative, RK4, and the adaptive IMEX scheme.

A second, independent implementation of the corrected model of
docs/paper-corrections.md (the numpy one is :mod:`flexjoint_mj.dynamics`), written in
scalar floats for numba so that the batched closed-loop twin spends no time on array
temporaries. State order of the
contract: ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]``.

The plant constants reach the kernels as one flat float64 row per run (see
:data:`PARAM_NAMES` and :func:`pack_params`), so that every closed loop of a batch
may have its own plant (Monte-Carlo parameter errors).

Two integrators, each also as a plant *advance* of :mod:`flexjoint_mj.twin.advance`
for the compiled loop: classical RK4 (:func:`rk4_step`, :func:`rk4_advance`) and the
adaptive ARK3(2)4L[2]SA of :mod:`flexjoint_mj.integration` (:func:`ark_step`,
:func:`advance_period`, :func:`ark_advance`). The step control and the link-speed
Newton solve here (:func:`solve_link_speeds`, :func:`clipped_step`,
:func:`step_factor`) are also what the MuJoCo kernels of
:mod:`flexjoint_mj.plant.stage_kernels` run, so that all plants take the same steps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from flexjoint_mj import _kernel_cache
from flexjoint_mj import integration as ig
from flexjoint_mj.params import PAPER_PLANT, PER_JOINT_FIELDS, PlantParams
from flexjoint_mj.twin.advance import (
    M_ACCEPTED,
    M_EVALUATIONS,
    M_FE,
    M_FI,
    M_FRESH,
    M_REJECTED,
    M_STEP,
    S_PERIOD,
    S_STEP,
)

__all__ = [
    "PARAM_NAMES",
    "N_PARAMS",
    "N_STATE",
    "pack_params",
    "derivative",
    "rk4_step",
    "as_tuple",
    "derivative_batch",
    "rk4_step_batch",
    "explicit_rates",
    "implicit_rates",
    "solve_link_speeds",
    "clipped_step",
    "step_factor",
    "ark_step",
    "advance_period",
    "rk4_advance",
    "ark_advance",
]

N_STATE = 10

# Flat layout of one plant row: every per-joint field as (joint 1, joint 2), in
# PER_JOINT_FIELDS order, then the scalars. The index constants below are that layout
# written out, because numba freezes module integers as compile-time constants; a test
# checks them against PARAM_NAMES.
PARAM_NAMES = tuple(
    f"{name}{joint}" for name in PER_JOINT_FIELDS for joint in (1, 2)
) + ("g", "voltage_limit", "coulomb_eps")
N_PARAMS = len(PARAM_NAMES)

_M, _LEN, _LC, _INERTIA, _VISC, _COUL = 0, 2, 4, 6, 8, 10
_RES, _IND, _KB, _KM, _JROT, _BROT, _GEAR, _STIFF = 12, 14, 16, 18, 20, 22, 24, 26
_G, _VLIM, _EPS = 28, 29, 30


def pack_params(params: PlantParams | Sequence[PlantParams] | None = None) -> np.ndarray:
    """Return the kernel rows of one or several plants.

    Parameters
    ----------
    params : PlantParams or sequence of PlantParams, optional
        Plant constants (SI units); default :data:`~flexjoint_mj.params.PAPER_PLANT`.

    Returns
    -------
    ndarray
        Shape ``(N_PARAMS,)`` for one plant, ``(B, N_PARAMS)`` for a sequence of B.
    """
    if params is None:
        params = PAPER_PLANT
    if isinstance(params, PlantParams):
        row = []
        for name in PER_JOINT_FIELDS:
            row.extend(getattr(params, name))
        row += [params.g, params.voltage_limit, params.coulomb_eps]
        return np.array(row, dtype=np.float64)
    rows = []
    for index, item in enumerate(params):
        if not isinstance(item, PlantParams):
            raise ValueError(
                f"params[{index}] is a {type(item).__name__}: give PlantParams objects"
            )
        rows.append(pack_params(item))
    if not rows:
        raise ValueError("params is an empty sequence: give one PlantParams per run")
    return np.stack(rows)


@njit(cache=True, fastmath=False, error_model="numpy")
def _coulomb(velocity, eps):
    # docs/model.md: tanh(v / eps) smoothing by default, the exact sign when eps == 0.
    if eps > 0.0:
        return math.tanh(velocity / eps)
    if velocity > 0.0:
        return 1.0
    if velocity < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _inertia(q2, p):
    """D(q) entries (d11, d12, d22), kg·m², docs/paper-corrections.md's corrected eq. (4)-(6).

    The grouping of the sums follows flexjoint_mj.dynamics so that both models round alike.
    """
    m1, m2 = p[_M], p[_M + 1]
    l1 = p[_LEN]
    lc1, lc2 = p[_LC], p[_LC + 1]
    coupling = m2 * l1 * lc2 * math.cos(q2)
    d22 = m2 * (lc2 * lc2) + p[_INERTIA + 1]
    d12 = m2 * (lc2 * lc2) + coupling + p[_INERTIA + 1]
    d11 = (m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2) + 2.0 * coupling
           + p[_INERTIA] + p[_INERTIA + 1])
    return d11, d12, d22


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _link_terms(x, p):
    """D(q), the Coriolis and gravity torques and the spring torques of state ``x``."""
    q1, q2, qm1, qm2, dq1, dq2 = x[0], x[1], x[2], x[3], x[4], x[5]
    m2, l1, lc2 = p[_M + 1], p[_LEN], p[_LC + 1]
    d11, d12, d22 = _inertia(q2, p)
    # eq. (3) with h = -m2·l1·lc2·sin q2: C(q, dq)·dq.
    h = -m2 * l1 * lc2 * math.sin(q2)
    coriolis1 = h * (2.0 * dq1 * dq2 + dq2 * dq2)
    coriolis2 = -h * dq1 * dq1
    # eq. (3): angles from the horizontal.
    g = p[_G]
    grav2 = m2 * lc2 * g * math.cos(q1 + q2)
    grav1 = (p[_M] * p[_LC] + m2 * l1) * g * math.cos(q1) + grav2
    spring1 = p[_STIFF] * (p[_GEAR] * qm1 - q1)
    spring2 = p[_STIFF + 1] * (p[_GEAR + 1] * qm2 - q2)
    return d11, d12, d22, coriolis1, coriolis2, grav1, grav2, spring1, spring2


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def derivative(x, u1, u2, p):
    """Return dx/dt of the reduced model as a tuple of 10 floats.

    Parameters
    ----------
    x : UniTuple(float64, 10)
        State (rad, rad/s, A). States travel as tuples, not arrays: numba keeps
        them in registers, with no array views to reference-count, which makes an
        RK4 step about 40 % faster than with scratch arrays.
    u1, u2 : float
        Motor voltages, V, applied as given (no saturation here).
    p : float64[N_PARAMS]
        Plant row from :func:`pack_params`.

    Returns
    -------
    UniTuple(float64, 10)
        ``[dq, dqm, ddq, ddqm, di]`` in the state order.
    """
    q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2 = x
    d11, d12, d22, coriolis1, coriolis2, grav1, grav2, spring1, spring2 = _link_terms(x, p)
    eps = p[_EPS]
    # Friction on joint i acts on dq_i (eq. (3)'s dq1 in both rows is a typo).
    fric1 = p[_VISC] * dq1 + p[_COUL] * _coulomb(dq1, eps)
    fric2 = p[_VISC + 1] * dq2 + p[_COUL + 1] * _coulomb(dq2, eps)
    r1, r2 = p[_GEAR], p[_GEAR + 1]
    # eq. (1): D(q)·ddq = K(r·qm - q) - C·dq - g - tau_f, solved by Cramer's rule.
    rhs1 = spring1 - coriolis1 - grav1 - fric1
    rhs2 = spring2 - coriolis2 - grav2 - fric2
    det = d11 * d22 - d12 * d12
    return (
        dq1,
        dq2,
        dqm1,
        dqm2,
        (d22 * rhs1 - d12 * rhs2) / det,
        (d11 * rhs2 - d12 * rhs1) / det,
        # eq. (2), (8): J·ddqm + B·dqm + r·K(r·qm - q) = Km·I.
        (p[_KM] * i1 - p[_BROT] * dqm1 - r1 * spring1) / p[_JROT],
        (p[_KM + 1] * i2 - p[_BROT + 1] * dqm2 - r2 * spring2) / p[_JROT + 1],
        # eq. (7): L·dI/dt = u - R·I - Kb·dqm.
        (u1 - p[_RES] * i1 - p[_KB] * dqm1) / p[_IND],
        (u2 - p[_RES + 1] * i2 - p[_KB + 1] * dqm2) / p[_IND + 1],
    )


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _shifted(x, a, k):
    """``x + a·k`` for 10-tuples."""
    return (x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3],
            x[4] + a * k[4], x[5] + a * k[5], x[6] + a * k[6], x[7] + a * k[7],
            x[8] + a * k[8], x[9] + a * k[9])


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _combined(x, s, k1, k2, k3, k4):
    """``x + s·(k1 + 2·k2 + 2·k3 + k4)`` for 10-tuples, grouped as dynamics.rk4_step."""
    return (x[0] + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            x[2] + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            x[3] + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            x[4] + s * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            x[5] + s * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            x[6] + s * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            x[7] + s * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            x[8] + s * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            x[9] + s * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]))


@njit(cache=True, fastmath=False, error_model="numpy")
def rk4_step(x, u1, u2, dt, p):
    """Return the state one classical RK4 step of ``dt`` seconds after ``x``.

    Parameters
    ----------
    x : UniTuple(float64, 10)
        State at the start of the step.
    u1, u2 : float
        Motor voltages held over the step, V.
    dt : float
        Step, s.
    p : float64[N_PARAMS]
        Plant row from :func:`pack_params`.

    Returns
    -------
    UniTuple(float64, 10)
        ``x + dt/6·(k1 + 2·k2 + 2·k3 + k4)``.
    """
    half = 0.5 * dt
    k1 = derivative(x, u1, u2, p)
    k2 = derivative(_shifted(x, half, k1), u1, u2, p)
    k3 = derivative(_shifted(x, half, k2), u1, u2, p)
    k4 = derivative(_shifted(x, dt, k3), u1, u2, p)
    return _combined(x, dt / 6.0, k1, k2, k3, k4)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def as_tuple(row):
    """Return a 10-state array row as a tuple (see :func:`derivative`)."""
    return (row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], row[9])


@njit(cache=True, fastmath=False, error_model="numpy")
def _derivative_rows(x, u, p, out):
    for b in range(x.shape[0]):
        rates = derivative(as_tuple(x[b]), u[b, 0], u[b, 1], p[b])
        for i in range(N_STATE):
            out[b, i] = rates[i]


@njit(cache=True, fastmath=False, error_model="numpy")
def _rk4_rows(x, u, dt, p, out):
    for b in range(x.shape[0]):
        after = rk4_step(as_tuple(x[b]), u[b, 0], u[b, 1], dt, p[b])
        for i in range(N_STATE):
            out[b, i] = after[i]


def _broadcast_rows(x, u, p):
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    if x.shape[-1:] != (N_STATE,):
        raise ValueError(f"x has shape {x.shape}: the last axis must hold the 10 states")
    if u.shape[-1:] != (2,):
        raise ValueError(f"u has shape {u.shape}: the last axis must hold the 2 voltages")
    if p.shape[-1:] != (N_PARAMS,):
        raise ValueError(
            f"plant rows have shape {p.shape}: the last axis must hold {N_PARAMS} "
            "constants (use pack_params)"
        )
    lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], p.shape[:-1])
    rows = int(np.prod(lead, dtype=np.int64))
    flat = [np.ascontiguousarray(np.broadcast_to(a, lead + a.shape[-1:]).reshape(rows, -1))
            for a in (x, u, p)]
    return lead, flat


def derivative_batch(x, u, params=None):
    """Return dx/dt for states ``x (..., 10)`` under voltages ``u (..., 2)``.

    Parameters
    ----------
    x : array_like, shape ``(..., 10)``
        States (rad, rad/s, A).
    u : array_like, shape ``(..., 2)``
        Voltages, V, applied as given.
    params : PlantParams or ndarray, optional
        One plant, or kernel rows ``(..., N_PARAMS)`` from :func:`pack_params` that
        broadcast against the states. Default the paper's plant.

    Returns
    -------
    ndarray, shape ``(..., 10)``
        The derivatives, with the broadcast leading axes.
    """
    rows = params if isinstance(params, np.ndarray) else pack_params(params)
    lead, (xf, uf, pf) = _broadcast_rows(x, u, rows)
    out = np.empty_like(xf)
    _derivative_rows(xf, uf, pf, out)
    return out.reshape(lead + (N_STATE,))


def rk4_step_batch(x, u, dt, params=None):
    """Return the states one RK4 step of ``dt`` seconds after ``x (..., 10)``.

    Parameters
    ----------
    x : array_like, shape ``(..., 10)``
        States (rad, rad/s, A).
    u : array_like, shape ``(..., 2)``
        Voltages held over the step, V.
    dt : float
        Step, s (finite, > 0).
    params : PlantParams or ndarray, optional
        As in :func:`derivative_batch`.

    Returns
    -------
    ndarray, shape ``(..., 10)``
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r}: the step must be finite and > 0 s")
    rows = params if isinstance(params, np.ndarray) else pack_params(params)
    lead, (xf, uf, pf) = _broadcast_rows(x, u, rows)
    out = np.empty_like(xf)
    _rk4_rows(xf, uf, float(dt), pf, out)
    return out.reshape(lead + (N_STATE,))


# -- the adaptive IMEX scheme (flexjoint_mj.integration, line by line) ------------------

_JIT = dict(cache=True, fastmath=False, error_model="numpy")
_ATOL, _REL = ig.ATOL, ig.REL
# The scheme's pieces down to the Newton solve are inlined into ark_advance (numba's IR
# inlining: the same operations, the same numbers). A call between compiled functions
# passes and reference-counts the plant row; inlined, the reduced model's periods cost
# 10-15 % less, at some 18 s more of first compilation (cached afterwards).


@njit(inline="always", **_JIT)
def explicit_rates(x, u1_v, u2_v, p):
    """Return ``f_E(x)``: the rates without Coulomb friction and without ``-R i / L``.

    Parameters
    ----------
    x : UniTuple(float64, 10)
        State (rad, rad/s, A).
    u1_v : float
        Held voltage of motor 1, V.
    u2_v : float
        Held voltage of motor 2, V.
    p : float64[N_PARAMS]
        Plant row.

    Returns
    -------
    UniTuple(float64, 10)
    """
    q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2 = x
    d11, d12, d22, coriolis1, coriolis2, grav1, grav2, spring1, spring2 = _link_terms(x, p)
    r1, r2 = p[_GEAR], p[_GEAR + 1]
    rhs1 = spring1 - coriolis1 - grav1 - p[_VISC] * dq1
    rhs2 = spring2 - coriolis2 - grav2 - p[_VISC + 1] * dq2
    det = d11 * d22 - d12 * d12
    return (dq1, dq2, dqm1, dqm2,
            (d22 * rhs1 - d12 * rhs2) / det,
            (d11 * rhs2 - d12 * rhs1) / det,
            (p[_KM] * i1 - p[_BROT] * dqm1 - r1 * spring1) / p[_JROT],
            (p[_KM + 1] * i2 - p[_BROT + 1] * dqm2 - r2 * spring2) / p[_JROT + 1],
            (u1_v - p[_KB] * dqm1) / p[_IND],
            (u2_v - p[_KB + 1] * dqm2) / p[_IND + 1])


@njit(inline="always", **_JIT)
def implicit_rates(x, p):
    """Return ``f_I(x)``: ``-D^-1 c tanh(dq/eps)`` (link rows), ``-R i / L`` (current rows)."""
    d11, d12, d22 = _inertia(x[1], p)
    eps = p[_EPS]
    t1 = p[_COUL] * math.tanh(x[4] / eps)
    t2 = p[_COUL + 1] * math.tanh(x[5] / eps)
    det = d11 * d22 - d12 * d12
    return (0.0, 0.0, 0.0, 0.0,
            -(d22 * t1 - d12 * t2) / det, -(d11 * t2 - d12 * t1) / det, 0.0, 0.0,
            -p[_RES] * x[8] / p[_IND], -p[_RES + 1] * x[9] / p[_IND + 1])


solve_link_speeds = njit(inline="always", **_JIT)(ig.newton_link_speeds)
"""Solve ``M (v - z) + hg c tanh(v/eps) = 0`` for the link speeds v, rad/s: the damped
Newton iteration of :func:`flexjoint_mj.integration.newton_link_speeds`, compiled. ``M``
is the link inertia (``D(q)`` here; with MuJoCo the inverse of the link block of
``M(q)^-1``). Returns ``(v1, v2, iterations)``."""


@njit(inline="always", **_JIT)
def clipped_step(h, remaining):
    """The step to attempt with ``remaining`` seconds of the period left, and whether it ends it.

    A step that would end within a sliver of the period's end ends there; one that would
    leave less than itself is halved into two even steps (no sliver at the end).
    """
    if h >= remaining * (1.0 - ig.LAST_STEP_FRACTION):
        return remaining, True
    if h > 0.5 * remaining:
        return 0.5 * remaining, False
    return h, False


@njit(inline="always", **_JIT)
def step_factor(error_norm):
    """``clip(SAFETY norm^(-1/3), FACTOR_MIN, FACTOR_MAX)``; the minimum for a non-finite norm."""
    if not math.isfinite(error_norm):
        return ig.FACTOR_MIN
    return min(ig.FACTOR_MAX,
               max(ig.FACTOR_MIN, ig.SAFETY * max(error_norm, 1e-10) ** (-1.0 / 3.0)))


@njit(inline="always", **_JIT)
def error_weight(k, before, after):
    """The error weight of state entry ``k`` over a step from ``before`` to ``after``."""
    return ig.TOL * (_ATOL[k] + _REL[k] * max(abs(before), abs(after)))


@njit(inline="always", **_JIT)
def _point(x, h, a, fa, b, fb, c, fc, d, fd, e, fe_, f, ff):
    """``x + h (a fa + b fb + c fc + d fd + e fe + f ff)`` for 10-tuples, left to right."""
    return (x[0] + h * (a * fa[0] + b * fb[0] + c * fc[0] + d * fd[0] + e * fe_[0] + f * ff[0]),
            x[1] + h * (a * fa[1] + b * fb[1] + c * fc[1] + d * fd[1] + e * fe_[1] + f * ff[1]),
            x[2] + h * (a * fa[2] + b * fb[2] + c * fc[2] + d * fd[2] + e * fe_[2] + f * ff[2]),
            x[3] + h * (a * fa[3] + b * fb[3] + c * fc[3] + d * fd[3] + e * fe_[3] + f * ff[3]),
            x[4] + h * (a * fa[4] + b * fb[4] + c * fc[4] + d * fd[4] + e * fe_[4] + f * ff[4]),
            x[5] + h * (a * fa[5] + b * fb[5] + c * fc[5] + d * fd[5] + e * fe_[5] + f * ff[5]),
            x[6] + h * (a * fa[6] + b * fb[6] + c * fc[6] + d * fd[6] + e * fe_[6] + f * ff[6]),
            x[7] + h * (a * fa[7] + b * fb[7] + c * fc[7] + d * fd[7] + e * fe_[7] + f * ff[7]),
            x[8] + h * (a * fa[8] + b * fb[8] + c * fc[8] + d * fd[8] + e * fe_[8] + f * ff[8]),
            x[9] + h * (a * fa[9] + b * fb[9] + c * fc[9] + d * fd[9] + e * fe_[9] + f * ff[9]))


@njit(inline="always", **_JIT)
def _weighted(x, k, h, e1, i1, e2, i2, e3, i3, e4, i4):
    """Entry k of ``x + h (B1 f1 + B2 f2 + B3 f3 + B4 f4)`` with ``f_j = f_E(Y_j) + f_I(Y_j)``."""
    return x[k] + h * (ig.B1 * (e1[k] + i1[k]) + ig.B2 * (e2[k] + i2[k])
                       + ig.B3 * (e3[k] + i3[k]) + ig.B4 * (e4[k] + i4[k]))


@njit(inline="always", **_JIT)
def _implicit_stage(z, hg_s, fi_previous, p):
    """Stage value ``Y = Z + hg f_I(Y)``, ``f_I(Y) = (Y - Z) / hg``, and Newton iterations.

    Newton starts from ``z + hg f_I`` of the previous stage.
    """
    d11, d12, d22 = _inertia(z[1], p)
    v1, v2, iterations = solve_link_speeds(z[4], z[5], d11, d12, d22, hg_s, p[_COUL],
                                           p[_COUL + 1], p[_EPS], z[4] + hg_s * fi_previous[4],
                                           z[5] + hg_s * fi_previous[5])
    i1 = z[8] / (1.0 + hg_s * p[_RES] / p[_IND])
    i2 = z[9] / (1.0 + hg_s * p[_RES + 1] / p[_IND + 1])
    y = (z[0], z[1], z[2], z[3], v1, v2, z[6], z[7], i1, i2)
    fi = (0.0, 0.0, 0.0, 0.0, (v1 - z[4]) / hg_s, (v2 - z[5]) / hg_s, 0.0, 0.0,
          (i1 - z[8]) / hg_s, (i2 - z[9]) / hg_s)
    return y, fi, iterations


@njit(inline="always", **_JIT)
def ark_step(x, fe1, fi1, u1_v, u2_v, h_s, p):
    """One ARK3(2)4L[2]SA step of ``h_s`` seconds from ``x``.

    Parameters
    ----------
    x : UniTuple(float64, 10)
        State at the step's start.
    fe1 : UniTuple(float64, 10)
        ``f_E(x)`` (stage 1; reused by a retried step).
    fi1 : UniTuple(float64, 10)
        ``f_I(x)``.
    u1_v : float
        Held voltage of motor 1, V.
    u2_v : float
        Held voltage of motor 2, V.
    h_s : float
        Step, s.
    p : float64[N_PARAMS]
        Plant row.

    Returns
    -------
    x_new : UniTuple(float64, 10)
        Third-order solution.
    error_norm : float
        Weighted max norm of the embedded error estimate (accept at <= 1).
    newton : int
        Newton iterations of the three implicit stages.
    """
    hg = h_s * ig.GAMMA
    zero = fe1  # stands in for the unused terms (multiplied by 0.0)
    z2 = _point(x, h_s, ig.AE21, fe1, ig.AI21, fi1, 0.0, zero, 0.0, zero, 0.0, zero, 0.0, zero)
    y2, fi2, n2 = _implicit_stage(z2, hg, fi1, p)
    fe2 = explicit_rates(y2, u1_v, u2_v, p)
    z3 = _point(x, h_s, ig.AE31, fe1, ig.AI31, fi1, ig.AE32, fe2, ig.AI32, fi2, 0.0, zero,
                0.0, zero)
    y3, fi3, n3 = _implicit_stage(z3, hg, fi2, p)
    fe3 = explicit_rates(y3, u1_v, u2_v, p)
    z4 = _point(x, h_s, ig.AE41, fe1, ig.B1, fi1, ig.AE42, fe2, ig.B2, fi2, ig.AE43, fe3,
                ig.B3, fi3)
    y4, fi4, n4 = _implicit_stage(z4, hg, fi3, p)
    fe4 = explicit_rates(y4, u1_v, u2_v, p)
    x_new = (_weighted(x, 0, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 1, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 2, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 3, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 4, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 5, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 6, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 7, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 8, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4),
             _weighted(x, 9, h_s, fe1, fi1, fe2, fi2, fe3, fi3, fe4, fi4))
    worst = 0.0
    for k in range(N_STATE):
        error = h_s * (ig.E1 * (fe1[k] + fi1[k]) + ig.E2 * (fe2[k] + fi2[k])
                       + ig.E3 * (fe3[k] + fi3[k]) + ig.E4 * (fe4[k] + fi4[k]))
        worst = max(worst, abs(error) / error_weight(k, x[k], x_new[k]))
    return x_new, worst, n2 + n3 + n4


@njit(inline="always", **_JIT)
def advance_period(x, fe1, fi1, u1_v, u2_v, period_s, h_s, p):
    """Advance ``x`` over one control period at held voltages with adaptive ARK steps.

    Parameters
    ----------
    x : UniTuple(float64, 10)
        State at the period's start.
    fe1 : UniTuple(float64, 10)
        ``f_E(x)`` at these voltages.
    fi1 : UniTuple(float64, 10)
        ``f_I(x)``.
    u1_v : float
        Held voltage of motor 1, V.
    u2_v : float
        Held voltage of motor 2, V.
    period_s : float
        Control period, s (also the largest step).
    h_s : float
        Proposed first step, s.
    p : float64[N_PARAMS]
        Plant row.

    Returns
    -------
    x, fe1, fi1 : UniTuple(float64, 10)
        State at the period's end and its rates (the next period's first stage).
    h_s : float
        Proposed step for the next period, s.
    evaluations, accepted, rejected : int
        Work done, as :class:`flexjoint_mj.integration.IntegrationCounts` counts it.
    ok : bool
        False if the step control failed (a step rejected below ``H_MIN_S``).
    """
    t = 0.0
    h = min(h_s, period_s)
    evaluations, accepted, rejected = 0, 0, 0
    while True:
        remaining = period_s - t
        if remaining <= ig.END_FRACTION * period_s:
            break
        h, last = clipped_step(h, remaining)
        x_new, error_norm, _ = ark_step(x, fe1, fi1, u1_v, u2_v, h, p)
        evaluations += 3
        factor = step_factor(error_norm)
        if error_norm <= 1.0:
            x = x_new
            t = period_s if last else t + h
            h_s = min(h * factor, period_s)
            h = h_s
            fe1 = explicit_rates(x, u1_v, u2_v, p)
            fi1 = implicit_rates(x, p)
            evaluations += 1
            accepted += 1
        else:
            rejected += 1
            h = h * factor
            if not h >= ig.H_MIN_S:
                return x, fe1, fi1, h_s, evaluations, accepted, rejected, False
    return x, fe1, fi1, h_s, evaluations, accepted, rejected, True


@njit(inline="always", **_JIT)
def _row(memory, start):
    return (memory[start], memory[start + 1], memory[start + 2], memory[start + 3],
            memory[start + 4], memory[start + 5], memory[start + 6], memory[start + 7],
            memory[start + 8], memory[start + 9])


@njit(inline="always", **_JIT)
def _store(memory, start, values):
    for i in range(N_STATE):
        memory[start + i] = values[i]


@njit(inline="always", **_JIT)
def finish_period(memory, ok):
    """Return 1 for a finite state after a period; else write NaN into it and return 0."""
    for i in range(N_STATE):
        if not math.isfinite(memory[i]):
            ok = False
    if not ok:
        for i in range(N_STATE):
            memory[i] = math.nan
        return 0
    return 1


@njit(**_JIT)
def ark_advance(memory, u1, u2, p, settings, handle, work):
    """The adaptive scheme as a plant advance of :mod:`flexjoint_mj.twin.advance`."""
    x = _row(memory, 0)
    if memory[M_FRESH] == 1.0:
        # The closing evaluation of the last period is this period's first stage; only
        # the current rows of f_E depend on the new voltages (eq. (7)).
        fe1 = _row(memory, M_FE)
        fe1 = (fe1[0], fe1[1], fe1[2], fe1[3], fe1[4], fe1[5], fe1[6], fe1[7],
               (u1 - p[_KB] * x[6]) / p[_IND], (u2 - p[_KB + 1] * x[7]) / p[_IND + 1])
        fi1 = _row(memory, M_FI)
    else:
        fe1 = explicit_rates(x, u1, u2, p)
        fi1 = implicit_rates(x, p)
        memory[M_EVALUATIONS] += 1.0
    x, fe1, fi1, h, evaluations, accepted, rejected, ok = advance_period(
        x, fe1, fi1, u1, u2, settings[S_PERIOD], memory[M_STEP], p)
    _store(memory, 0, x)
    _store(memory, M_FE, fe1)
    _store(memory, M_FI, fi1)
    memory[M_STEP] = h
    memory[M_FRESH] = 1.0
    memory[M_EVALUATIONS] += evaluations
    memory[M_ACCEPTED] += accepted
    memory[M_REJECTED] += rejected
    return finish_period(memory, ok)


@njit(**_JIT)
def rk4_advance(memory, u1, u2, p, settings, handle, work):
    """Fixed-step RK4 of ``settings[S_STEP]`` s as a plant advance (twin/advance.py)."""
    x = _row(memory, 0)
    dt = settings[S_STEP]
    steps = int(settings[S_PERIOD] / dt + 0.5)  # a whole number, checked before the loop
    for _ in range(steps):
        x = rk4_step(x, u1, u2, dt, p)
    _store(memory, 0, x)
    memory[M_EVALUATIONS] += 4.0 * steps
    memory[M_ACCEPTED] += steps
    return finish_period(memory, True)


# The adaptive kernels compile in flexjoint_mj.integration's constants and Newton solve;
# numba's cache follows this file only (numba issue #1833), so follow that one too.
_kernel_cache.drop_stale((ark_advance, advance_period, ark_step, implicit_rates, explicit_rates,
                          solve_link_speeds, rk4_advance), ("flexjoint_mj.integration",),
                         "plant_kernels.dependencies.sha256")
