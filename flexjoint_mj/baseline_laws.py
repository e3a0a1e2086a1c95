"""The baselines' joint laws for the compiled twin (:mod:`flexjoint_mj.twin.law`).

Row ``[kp, kd]`` (V/rad, V·s/rad); ``u_kind`` is the gravity-compensation voltage
of the reference (zero without it), added before the saturation, as
:class:`flexjoint_mj.baselines.PDController` does. Compiled on first use.
"""

from __future__ import annotations

from numba import njit

__all__ = ["pd_law", "zero_law"]


@njit(cache=True, error_model="numpy")
def pd_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    """``clip(kp*z1 + kd*z2 + u_g, -limit, limit)``, V."""
    return min(max(row[0] * z1 + row[1] * z2 + u_kind, -limit), limit)


@njit(cache=True, error_model="numpy")
def zero_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    """No voltage of its own: the LQR kind's feedback is the loop's observer's, V."""
    return 0.0
