"""Compiled reduced flexible-joint model: state derivative and one RK4 step.

A second, independent implementation of NOTES.md's corrected model (the numpy one
is :mod:`flexjoint_mj.dynamics`), written in scalar floats for numba so that the
batched closed-loop twin spends no time on array temporaries. State order of the
contract: ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]``.

The plant constants reach the kernels as one flat float64 row per run (see
:data:`PARAM_NAMES` and :func:`pack_params`), so that every closed loop of a batch
may have its own plant (Monte-Carlo parameter errors).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numba import njit

from flexjoint_mj.params import PAPER_PLANT, PER_JOINT_FIELDS, PlantParams

__all__ = [
    "PARAM_NAMES",
    "N_PARAMS",
    "N_STATE",
    "pack_params",
    "derivative",
    "rk4_step",
    "derivative_batch",
    "rk4_step_batch",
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


@njit(cache=True, fastmath=False)
def _coulomb(velocity, eps):
    # NOTES.md: tanh(v / eps) smoothing by default, the exact sign when eps == 0.
    if eps > 0.0:
        return math.tanh(velocity / eps)
    if velocity > 0.0:
        return 1.0
    if velocity < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, fastmath=False)
def derivative(x, u1, u2, p, out):
    """Write dx/dt of the reduced model into ``out`` (10 floats).

    Parameters
    ----------
    x : float64[10]
        State (rad, rad/s, A).
    u1, u2 : float
        Motor voltages, V, applied as given (no saturation here).
    p : float64[N_PARAMS]
        Plant row from :func:`pack_params`.
    out : float64[10]
        Receives the derivative; must not alias ``x``.
    """
    q2 = x[1]
    dq1, dq2 = x[4], x[5]
    dqm1, dqm2 = x[6], x[7]
    i1, i2 = x[8], x[9]
    m1, m2 = p[_M], p[_M + 1]
    l1 = p[_LEN]
    lc1, lc2 = p[_LC], p[_LC + 1]
    # NOTES.md: corrected eq. (4)-(6). The grouping of the sums follows
    # flexjoint_mj.dynamics so that both models round alike.
    coupling = m2 * l1 * lc2 * math.cos(q2)
    d22 = m2 * (lc2 * lc2) + p[_INERTIA + 1]
    d12 = m2 * (lc2 * lc2) + coupling + p[_INERTIA + 1]
    d11 = (m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2) + 2.0 * coupling
           + p[_INERTIA] + p[_INERTIA + 1])
    # eq. (3) with h = -m2·l1·lc2·sin q2: C(q, dq)·dq.
    h = -m2 * l1 * lc2 * math.sin(q2)
    coriolis1 = h * (2.0 * dq1 * dq2 + dq2 * dq2)
    coriolis2 = -h * dq1 * dq1
    # eq. (3): angles from the horizontal.
    g = p[_G]
    cos12 = math.cos(x[0] + q2)
    grav2 = m2 * lc2 * g * cos12
    grav1 = (m1 * lc1 + m2 * l1) * g * math.cos(x[0]) + grav2
    eps = p[_EPS]
    # Friction on joint i acts on dq_i (NOTES.md corrects eq. (3)'s dq1 in both rows).
    fric1 = p[_VISC] * dq1 + p[_COUL] * _coulomb(dq1, eps)
    fric2 = p[_VISC + 1] * dq2 + p[_COUL + 1] * _coulomb(dq2, eps)
    r1, r2 = p[_GEAR], p[_GEAR + 1]
    spring1 = p[_STIFF] * (r1 * x[2] - x[0])
    spring2 = p[_STIFF + 1] * (r2 * x[3] - q2)
    # eq. (1): D(q)·ddq = K(r·qm - q) - C·dq - g - tau_f, solved by Cramer's rule.
    rhs1 = spring1 - coriolis1 - grav1 - fric1
    rhs2 = spring2 - coriolis2 - grav2 - fric2
    det = d11 * d22 - d12 * d12
    out[0] = dq1
    out[1] = dq2
    out[2] = dqm1
    out[3] = dqm2
    out[4] = (d22 * rhs1 - d12 * rhs2) / det
    out[5] = (d11 * rhs2 - d12 * rhs1) / det
    # eq. (2), (8): J·ddqm + B·dqm + r·K(r·qm - q) = Km·I.
    out[6] = (p[_KM] * i1 - p[_BROT] * dqm1 - r1 * spring1) / p[_JROT]
    out[7] = (p[_KM + 1] * i2 - p[_BROT + 1] * dqm2 - r2 * spring2) / p[_JROT + 1]
    # eq. (7): L·dI/dt = u - R·I - Kb·dqm.
    out[8] = (u1 - p[_RES] * i1 - p[_KB] * dqm1) / p[_IND]
    out[9] = (u2 - p[_RES + 1] * i2 - p[_KB + 1] * dqm2) / p[_IND + 1]


@njit(cache=True, fastmath=False)
def rk4_step(x, u1, u2, dt, p, work):
    """Advance ``x`` in place by one classical RK4 step of ``dt`` seconds.

    Parameters
    ----------
    x : float64[10]
        State, overwritten with the state at ``t + dt``.
    u1, u2 : float
        Motor voltages held over the step, V.
    dt : float
        Step, s.
    p : float64[N_PARAMS]
        Plant row from :func:`pack_params`.
    work : float64[5, 10]
        Scratch: the four slopes and the stage state.
    """
    k1, k2, k3, k4, stage = work[0], work[1], work[2], work[3], work[4]
    half = 0.5 * dt
    derivative(x, u1, u2, p, k1)
    for i in range(N_STATE):
        stage[i] = x[i] + half * k1[i]
    derivative(stage, u1, u2, p, k2)
    for i in range(N_STATE):
        stage[i] = x[i] + half * k2[i]
    derivative(stage, u1, u2, p, k3)
    for i in range(N_STATE):
        stage[i] = x[i] + dt * k3[i]
    derivative(stage, u1, u2, p, k4)
    sixth = dt / 6.0
    for i in range(N_STATE):
        x[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, fastmath=False)
def _derivative_rows(x, u, p, out):
    for b in range(x.shape[0]):
        derivative(x[b], u[b, 0], u[b, 1], p[b], out[b])


@njit(cache=True, fastmath=False)
def _rk4_rows(x, u, dt, p, out):
    work = np.empty((5, N_STATE))
    for b in range(x.shape[0]):
        out[b] = x[b]
        rk4_step(out[b], u[b, 0], u[b, 1], dt, p[b], work)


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
