"""Reference feed-forward: the motor voltages that make the nominal model follow a reference.

The link angle of the flexible-joint arm is a flat output: from a reference ``qd(t)``
and its derivatives every other signal of the model follows algebraically,

    tau  = D(qd) qd'' + C(qd, qd') qd' + g(qd) + b qd' + c tanh(qd' / eps_ff)   eq. (1)
    qm_d = (qd + tau / K) / r                                                   spring
    I_d  = (J qm_d'' + B qm_d' + r tau) / Km                                    eqs. (2), (8)
    u_d  = R I_d + L I_d' + Kb qm_d'                                            eq. (7)

``u_d`` itself needs ``qd`` up to its fifth derivative. The plant holds each voltage
over a control period ``[t_k, t_k + T]``, and the right voltage to hold is the
period mean of ``u_d``, which needs only four (integrate eq. (7) over the period):

    u_k = (R ∫I_d + L (I_d(t_k+1) - I_d(t_k)) + Kb (qm_d(t_k+1) - qm_d(t_k))) / T
    ∫I_d = (J Δqm_d' + B Δqm_d + r ∫tau) / Km

with ``∫tau`` by the two-point Hermite rule ``T/2 (tau_k + tau_k+1) + T²/12 (tau'_k -
tau'_k+1)`` (error ``T⁵/720 max|tau''''|``). With ``u_k`` the period mean, the integrated
circuit equation holds exactly over every period, so the error of the zero-order
hold does not accumulate. The derivatives of ``tau`` go through the model in Taylor
(jet) arithmetic: each signal is an array of normalised Taylor coefficients
``f^(j) / j!`` along axis 0, so nothing is differentiated numerically.

The Coulomb term: with the plant's own smoothing (``eps = 1e-3`` rad/s) the torque
of a reversing link flips by ``2c`` within a few milliseconds, and feeding that
forward asks for hundreds of volts where the reference speed crosses zero (a sine).
The feed-forward therefore smooths it with its own ``coulomb_eps``
(:data:`FEEDFORWARD_COULOMB_EPS`): a feed-forward is a model, and feedback handles
the difference. ``coulomb_eps=None`` uses the model's own.

Everything here is numpy and pure: no MuJoCo, no files. The functions take any
reference with ``derivatives(t, order)`` (:mod:`flexjoint_mj.scenarios`).
"""

from __future__ import annotations

import math

import numpy as np

from flexjoint_mj.params import PAPER_PLANT, PlantParams

__all__ = [
    "FEEDFORWARD_MODES",
    "FEEDFORWARD_COULOMB_EPS",
    "check_feedforward",
    "planned_voltages_mode",
    "is_adaptive",
    "link_torque_jet",
    "flat_signals",
    "desired_state",
    "feedforward_voltages",
]

FEEDFORWARD_MODES = ("none", "flatness", "flatness+start", "flatness+adaptive",
                     "flatness+start+adaptive")
"""``"none"``: feedback only; ``"flatness"``: add :func:`feedforward_voltages`;
``"flatness+start"``: the same after a planned start from the scenario's initial state
onto the reference (:mod:`flexjoint_mj.start_plan`); either with ``"+adaptive"``: corrected
while running by the motors' voltage equations identified online
(:mod:`flexjoint_mj.adaptation`)."""

FEEDFORWARD_COULOMB_EPS = 1e-2  # rad/s
"""Smoothing of the Coulomb term in the feed-forward's model (see the module docstring)."""


def check_feedforward(mode: object) -> str:
    """Return ``mode`` if it is one of :data:`FEEDFORWARD_MODES`; ``ValueError`` otherwise."""
    if mode not in FEEDFORWARD_MODES:
        raise ValueError(f"feedforward = {mode!r}: choose one of "
                         f"{', '.join(map(repr, FEEDFORWARD_MODES))}")
    return str(mode)


def planned_voltages_mode(mode: str) -> str:
    """Return the mode whose voltages ``mode`` plays before any online correction.

    ``"flatness+start+adaptive"`` plays the voltages of ``"flatness+start"``, and so on.
    """
    mode = check_feedforward(mode)
    return mode.removesuffix("+adaptive")


def is_adaptive(mode: str) -> bool:
    """Return whether feed-forward ``mode`` identifies the motors online."""
    return check_feedforward(mode).endswith("+adaptive")


# --- jets: normalised Taylor coefficients along axis 0 -----------------------------

def _to_jet(derivatives: np.ndarray) -> np.ndarray:
    scale = np.array([1.0 / math.factorial(j) for j in range(derivatives.shape[0])])
    return derivatives * scale.reshape((-1,) + (1,) * (derivatives.ndim - 1))


def _from_jet(jet: np.ndarray) -> np.ndarray:
    scale = np.array([float(math.factorial(j)) for j in range(jet.shape[0])])
    return jet * scale.reshape((-1,) + (1,) * (jet.ndim - 1))


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The jet of ``a·b`` (Cauchy product of the coefficients)."""
    out = np.zeros(np.broadcast_shapes(a.shape, b.shape))
    for k in range(len(out)):
        for i in range(k + 1):
            out[k] = out[k] + a[i] * b[k - i]
    return out


def _sin_cos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jets of ``sin x`` and ``cos x``, from ``s' = c x'`` and ``c' = -s x'``."""
    sine, cosine = np.zeros_like(x), np.zeros_like(x)
    sine[0], cosine[0] = np.sin(x[0]), np.cos(x[0])
    for k in range(1, x.shape[0]):
        for j in range(1, k + 1):
            sine[k] = sine[k] + j * x[j] * cosine[k - j] / k
            cosine[k] = cosine[k] - j * x[j] * sine[k - j] / k
    return sine, cosine


def _tanh(x: np.ndarray) -> np.ndarray:
    """Jet of ``tanh x``, from ``y' = (1 - y²) x'``."""
    y, slope = np.zeros_like(x), np.zeros_like(x)  # slope = 1 - y²
    y[0] = np.tanh(x[0])
    slope[0] = 1.0 - y[0] * y[0]
    for k in range(1, x.shape[0]):
        for j in range(1, k + 1):
            y[k] = y[k] + j * x[j] * slope[k - j] / k
        for i in range(k + 1):
            slope[k] = slope[k] - y[i] * y[k - i]
    return y


# --- the flat map -----------------------------------------------------------------

def link_torque_jet(derivatives: np.ndarray, model: PlantParams = PAPER_PLANT, *,
                    coulomb_eps: float | None = FEEDFORWARD_COULOMB_EPS) -> np.ndarray:
    """Return the jet of the spring torque ``tau`` that moves the links along the reference.

    Parameters
    ----------
    derivatives : ndarray, shape ``(order + 3, ..., 2)``
        The reference angles and their derivatives (row ``j``: rad/s^j).
    model : PlantParams
        The model the feed-forward believes in.
    coulomb_eps : float or None
        Smoothing of the Coulomb term, rad/s (None: the model's own).

    Returns
    -------
    ndarray, shape ``(order + 1, ..., 2)``
        Normalised Taylor coefficients of ``tau`` (N·m), eq. (1) with the corrected
        terms of :mod:`flexjoint_mj.dynamics`.
    """
    order = derivatives.shape[0] - 3
    if order < 0:
        raise ValueError("link_torque_jet needs the reference and at least two derivatives")
    (m1, m2), l1, (lc1, lc2), (inertia1, inertia2) = model.m, model.l[0], model.lc, model.I
    terms = order + 1
    q = _to_jet(derivatives[0:terms])
    dq = _to_jet(derivatives[1:terms + 1])
    ddq = _to_jet(derivatives[2:terms + 2])
    sin2, cos2 = _sin_cos(q[..., 1])
    _, cos1 = _sin_cos(q[..., 0])
    _, cos12 = _sin_cos(q[..., 0] + q[..., 1])
    coupling = m2 * l1 * lc2 * cos2
    d11 = 2.0 * coupling
    d11[0] = d11[0] + m1 * lc1**2 + m2 * (l1**2 + lc2**2) + inertia1 + inertia2
    d12 = coupling.copy()
    d12[0] = d12[0] + m2 * lc2**2 + inertia2
    d22 = m2 * lc2**2 + inertia2
    h = -m2 * l1 * lc2 * sin2  # eq. (3)
    dq1, dq2 = dq[..., 0], dq[..., 1]
    coriolis1 = _product(h, 2.0 * _product(dq1, dq2) + _product(dq2, dq2))
    coriolis2 = -_product(h, _product(dq1, dq1))
    gravity2 = m2 * lc2 * model.g * cos12
    gravity1 = (m1 * lc1 + m2 * l1) * model.g * cos1 + gravity2
    tau1 = _product(d11, ddq[..., 0]) + _product(d12, ddq[..., 1]) + coriolis1 + gravity1
    tau2 = _product(d12, ddq[..., 0]) + d22 * ddq[..., 1] + coriolis2 + gravity2
    tau = np.stack([tau1, tau2], axis=-1) + np.asarray(model.b) * dq
    eps = model.coulomb_eps if coulomb_eps is None else float(coulomb_eps)
    if not eps > 0.0:
        raise ValueError(f"coulomb_eps = {eps!r}: the feed-forward needs a smoothed Coulomb "
                         "term (> 0 rad/s); the exact sign has no derivatives")
    return tau + np.asarray(model.c) * _tanh(dq / eps)


def flat_signals(derivatives: np.ndarray, model: PlantParams = PAPER_PLANT, *,
                 coulomb_eps: float | None = FEEDFORWARD_COULOMB_EPS) -> dict[str, np.ndarray]:
    """Return the model's signals along a reference: spring torque, rotor angle, current.

    Parameters
    ----------
    derivatives : ndarray, shape ``(5, ..., 2)``
        The reference angles and their first four derivatives.
    model : PlantParams
        The model the feed-forward believes in.
    coulomb_eps : float or None
        Smoothing of the Coulomb term, rad/s (None: the model's own).

    Returns
    -------
    dict of str to ndarray
        ``tau`` ``(3, ..., 2)`` (the torque and its first two derivatives, N·m/s^j),
        ``qm`` ``(3, ..., 2)`` (rotor angle and two derivatives, rad/s^j), ``current``
        ``(..., 2)`` (A).
    """
    if derivatives.shape[0] != 5:
        raise ValueError(f"flat_signals needs the reference and four derivatives, got "
                         f"{derivatives.shape[0]} rows")
    tau = _from_jet(link_torque_jet(derivatives, model, coulomb_eps=coulomb_eps))
    r = np.asarray(model.r)
    qm = (derivatives[0:3] + tau / np.asarray(model.K)) / r
    current = (np.asarray(model.J) * qm[2] + np.asarray(model.B) * qm[1] + r * tau[0]) \
        / np.asarray(model.Km)
    return {"tau": tau, "qm": qm, "current": current}


def desired_state(derivatives: np.ndarray, model: PlantParams = PAPER_PLANT, *,
                  coulomb_eps: float | None = FEEDFORWARD_COULOMB_EPS) -> np.ndarray:
    """Return the model's state along the reference, ``(..., 10)`` (the matching start).

    Parameters
    ----------
    derivatives : ndarray, shape ``(5, ..., 2)``
        The reference angles and their first four derivatives.
    model : PlantParams
        The model the feed-forward believes in.
    coulomb_eps : float or None
        Smoothing of the Coulomb term, rad/s.

    Returns
    -------
    ndarray, shape ``(..., 10)``
        ``[qd, qm_d, qd', qm_d', I_d]`` in the package's state order.
    """
    signals = flat_signals(derivatives, model, coulomb_eps=coulomb_eps)
    return np.concatenate([derivatives[0], signals["qm"][0], derivatives[1],
                           signals["qm"][1], signals["current"]], axis=-1)


def feedforward_voltages(derivatives: np.ndarray, period_s: float,
                         model: PlantParams = PAPER_PLANT, *,
                         coulomb_eps: float | None = FEEDFORWARD_COULOMB_EPS) -> np.ndarray:
    """Return the period-mean flatness voltages at the samples of a run, V.

    Parameters
    ----------
    derivatives : ndarray, shape ``(5, N + 1, 2)``
        The reference and its first four derivatives at ``t_k = k·period_s``.
    period_s : float
        Control period ``T``, s.
    model : PlantParams
        The model the feed-forward believes in (the nominal plant).
    coulomb_eps : float or None
        Smoothing of the Coulomb term, rad/s (None: the model's own).

    Returns
    -------
    ndarray, shape ``(N + 1, 2)``
        Row ``k``: the mean of ``u_d`` over ``[t_k, t_k+1]``; the last row repeats the
        one before, as every voltage record of the package does. Not clipped: the
        plant's limit applies to feed-forward plus feedback.
    """
    if derivatives.ndim != 3 or derivatives.shape[0] != 5 or derivatives.shape[1] < 2:
        raise ValueError(f"derivatives have shape {derivatives.shape}: expected "
                         "(5, N + 1, 2) with at least two samples")
    period = float(period_s)
    if not (math.isfinite(period) and period > 0.0):
        raise ValueError(f"period_s = {period_s!r}: must be a positive number of seconds")
    signals = flat_signals(derivatives, model, coulomb_eps=coulomb_eps)
    tau, qm, current = signals["tau"], signals["qm"], signals["current"]
    torque_integral = (0.5 * period * (tau[0, :-1] + tau[0, 1:])
                       + period * period / 12.0 * (tau[1, :-1] - tau[1, 1:]))
    current_integral = (np.asarray(model.J) * np.diff(qm[1], axis=0)
                        + np.asarray(model.B) * np.diff(qm[0], axis=0)
                        + np.asarray(model.r) * torque_integral) / np.asarray(model.Km)
    mean = (np.asarray(model.R) * current_integral
            + np.asarray(model.L) * np.diff(current, axis=0)
            + np.asarray(model.Kb) * np.diff(qm[0], axis=0)) / period
    return np.concatenate([mean, mean[-1:]], axis=0)
