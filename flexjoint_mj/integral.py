"""Integral action on the link-angle error, for a controller of any kind.

A controller may carry an integral gain per joint, ``k_I`` in V/(rad·s) (the
``integral_gain`` of its class and of its parameter file; zero, the default, is no
integral at all). Every closed loop of the package (the per-step loop on either
plant, the twin's compiled kernel and its numpy reference) applies it the same way,
after the kind's own law, at each control period ``k`` of length ``T``:

1. the kind's law gives ``u0`` from the reference and the measurement, already within
   the controller's ``± U`` (its ``voltage_limit``);
2. the integral ``z`` (V, zero at the start) joins it: ``w = u0 + z``, and the
   controller's voltage is ``u = clip(w, -U, U)``;
3. the feed-forward and disturbance ``a`` join that before the plant's own limit
   ``± V`` (as without integral): the plant receives ``clip(u + a, -V, V)``;
4. the integral then advances by the error the controller saw, ``ε = q_ref(t_k) - q̂``
   (``q̂`` the measured, delayed link angle the law saw),
   ``z ← z + T · k_I · ε``, except while the voltage is held at a limit in the
   direction that step would push it: not when ``w > U`` or ``u + a > V`` and
   ``ε > 0``, nor when ``w < -U`` or ``u + a < -V`` and ``ε < 0`` (conditional
   integration, so that the integral does not wind up while the motor cannot
   follow it, and unwinds as soon as the error turns).

The voltage of period ``k`` therefore holds the integral of the errors up to period
``k - 1`` (forward rectangle rule). A joint whose gain is zero skips all of it, so a
controller without integral runs bit for bit as it always did.

Why a loop-level integral: the reference feed-forward comes from the nominal model,
and an error in the winding resistance, the torque constant or a mass turns the
holding current's voltage into a steady offset of the link; feedback with only the
error and its rate answers that with a steady error proportional to it
(docs/deployable-control.md measures it).

Pure numpy; no MuJoCo, no files.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["NO_INTEGRAL", "check_integral_gain", "integral_step", "has_integral"]

NO_INTEGRAL = (0.0, 0.0)
"""The integral gains of a controller without integral action, V/(rad·s)."""


def check_integral_gain(value: Any, owner: str = "integral_gain") -> tuple[float, float]:
    """Return two integral gains as finite floats >= 0, V/(rad·s).

    Parameters
    ----------
    value : sequence of two numbers
        Joint 1's and joint 2's gain.
    owner : str
        The name the message gives the value.

    Returns
    -------
    tuple of float

    Raises
    ------
    ValueError
        Unless ``value`` is two finite numbers >= 0 (booleans are not numbers here).
    """
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"{owner} = {value!r}: give two numbers >= 0, V/(rad·s), "
                         "joint 1's and joint 2's")
    gains = []
    for joint, item in enumerate(value, start=1):
        number = math.nan
        if not isinstance(item, (bool, np.bool_)):
            try:
                number = float(item)
            except (TypeError, ValueError):
                number = math.nan
        if not (math.isfinite(number) and number >= 0.0):
            raise ValueError(f"{owner}[{joint - 1}] = {item!r} (joint {joint}): must be a "
                             "finite number >= 0, V/(rad·s)")
        gains.append(number)
    return gains[0], gains[1]


def has_integral(gains: Any) -> bool:
    """Whether either of two integral gains is nonzero."""
    return bool(np.any(np.asarray(gains, dtype=float) != 0.0))


def integral_step(u0: np.ndarray, integral_v: np.ndarray, gains: np.ndarray,
                  error_rad: np.ndarray, added_v: np.ndarray, period_s: float,
                  control_limit_v: float, plant_limit_v: Any) -> tuple[np.ndarray, np.ndarray]:
    """One period of the integral action (the module docstring's steps 2 and 4).

    Parameters
    ----------
    u0 : ndarray, shape (..., 2)
        The kind's voltages, V, within ``± control_limit_v``.
    integral_v : ndarray, shape (..., 2)
        The integrals ``z`` before this period, V.
    gains : ndarray, shape (..., 2)
        The integral gains ``k_I``, V/(rad·s); a zero gain leaves its joint untouched.
    error_rad : ndarray, shape (..., 2)
        The error the law saw, ``q_ref - q̂``, rad.
    added_v : ndarray, shape (..., 2)
        Feed-forward plus disturbance of this period, V.
    period_s : float
        The control period ``T``, s.
    control_limit_v : float
        The controller's limit ``U``, V.
    plant_limit_v : float or ndarray, shape (..., 1)
        The plant's limit ``V``, V.

    Returns
    -------
    u : ndarray, shape (..., 2)
        The controller's voltages, V.
    integral_v : ndarray, shape (..., 2)
        The integrals after this period, V.
    """
    active = gains != 0.0
    wanted = u0 + integral_v
    u = np.minimum(np.maximum(wanted, -control_limit_v), control_limit_v)
    total = u + added_v
    high = (wanted > control_limit_v) | (total > plant_limit_v)
    low = (wanted < -control_limit_v) | (total < -plant_limit_v)
    held = (high & (error_rad > 0.0)) | (low & (error_rad < 0.0))
    advanced = np.where(held, integral_v, integral_v + period_s * gains * error_rad)
    return np.where(active, u, u0), np.where(active, advanced, integral_v)
