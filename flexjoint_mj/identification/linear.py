"""The start of a fit: what the model makes linear in its constants, by least squares.

Two of the model's three equations are linear in constants once the angles' rates are
known (docs/model.md):

- each rotor, ``J q̈m + B q̇m + r K (r qm - q) = Km i``, and without currents the same
  with ``i = (u - Kb q̇m) / R`` (the armature's 0.6 ms lag left out):
  ``u = (J R/Km) q̈m + (B R/Km + Kb) q̇m + (r K R/Km)(r qm - q)``;
- the links, ``D(q) q̈ + C(q, q̇) q̇ + g(q) + b q̇ + c sign(q̇) = K (r qm - q)``, in their
  base inertial parameters ``π1 = m1 lc1² + m2 l1² + I1``, ``π2 = m2 lc2² + I2``,
  ``π3 = m2 lc2`` (``m2 l1 lc2 = l1 π3``), ``π4 = m1 lc1 + m2 l1`` and the friction.

The rates come from the measured angles by a Savitzky-Golay filter (a local cubic fit,
zero phase), and every signal of an equation passes the same filter, so that the
filter does not bias one side against the other. The quantisation of the encoders is
then spread over the window rather than differentiated raw. The result starts the
output-error fit (:mod:`flexjoint_mj.identification.fit`), which accounts for the
measurement exactly; only its fitted terms are taken, and a value out of its physical
range (or more than 2.5 times off the base plant's) is left at the base plant's.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from flexjoint_mj.identification.parameters import Terms, with_values
from flexjoint_mj.identification.runs import RunData
from flexjoint_mj.params import PlantParams

__all__ = ["linear_start", "SMOOTHING_WINDOW_S"]

SMOOTHING_WINDOW_S = 0.025  # s: spans the rotor's few-ms dynamics, averages ~25 counts


def _smoothed(run: RunData, signal: np.ndarray, deriv: int) -> np.ndarray:
    period = run.period_s
    window = max(5, int(round(SMOOTHING_WINDOW_S / period)) | 1)
    return savgol_filter(signal, window, 3, deriv=deriv, delta=period, axis=0)


def _rates(run: RunData) -> dict[str, np.ndarray]:
    out = {}
    for name, signal in (("q", run.q_measured), ("qm", run.qm_measured)):
        for deriv, suffix in ((0, ""), (1, "_d"), (2, "_dd")):
            out[name + suffix] = _smoothed(run, signal, deriv)
    out["u"] = _smoothed(run, run.voltage, 0)
    if run.current is not None:
        out["i"] = _smoothed(run, run.current, 0)
    # Drop the ends, where the window is truncated.
    edge = max(5, int(round(SMOOTHING_WINDOW_S / run.period_s)))
    return {name: value[edge:-edge] for name, value in out.items()}


def _motor_rows(rates, base: PlantParams, joint: int):
    """Regressor and target of one motor: unknowns (J, B, K) in SI units."""
    r, km, res, kb = (getattr(base, name)[joint] for name in ("r", "Km", "R", "Kb"))
    w, dw = rates["qm_d"][:, joint], rates["qm_dd"][:, joint]
    stretch = r * rates["qm"][:, joint] - rates["q"][:, joint]
    if "i" in rates:
        return np.stack([dw, w, r * stretch], axis=1), km * rates["i"][:, joint]
    # u - Kb w = (R/Km)(J dw + B w + r K stretch)
    gain = res / km
    return (gain * np.stack([dw, w, r * stretch], axis=1),
            rates["u"][:, joint] - kb * w)


def _link_rows(rates, plant: PlantParams):
    """Regressor and target of both links: unknowns (π1, π2, π3, π4, b1, b2, c1, c2)."""
    q, dq, ddq = rates["q"], rates["q_d"], rates["q_dd"]
    l1, g, eps = plant.l[0], plant.g, plant.coulomb_eps
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    n = q.shape[0]
    rows = np.zeros((2, n, 8))
    rows[0, :, 0] = ddq[:, 0]
    rows[:, :, 1] = (ddq[:, 0] + ddq[:, 1])[None, :]
    rows[0, :, 2] = (l1 * c2 * (2 * ddq[:, 0] + ddq[:, 1])
                     - l1 * s2 * (2 * dq[:, 0] * dq[:, 1] + dq[:, 1] ** 2) + g * c12)
    rows[1, :, 2] = l1 * c2 * ddq[:, 0] + l1 * s2 * dq[:, 0] ** 2 + g * c12
    rows[0, :, 3] = g * c1
    rows[0, :, 4] = dq[:, 0]
    rows[1, :, 5] = dq[:, 1]
    sign = np.tanh(dq / eps) if eps > 0 else np.sign(dq)
    rows[0, :, 6] = sign[:, 0]
    rows[1, :, 7] = sign[:, 1]
    r, stiffness = np.asarray(plant.r), np.asarray(plant.K)
    torque = stiffness * (r * rates["qm"] - q)
    return rows.reshape(2 * n, 8), torque.T.reshape(2 * n)


def linear_start(runs: list[RunData], terms: Terms) -> PlantParams:
    """Return the base plant with the fitted terms set by the linear regressions.

    Parameters
    ----------
    runs : list of RunData
        The recorded runs.
    terms : Terms
        What is fitted, against its base plant.

    Returns
    -------
    PlantParams
        The start of the output-error fit.
    """
    base = terms.base
    rates = [_rates(run) for run in runs]
    wanted = {(t.field, t.joint) for t in terms.terms}
    values = {(t.field, t.joint): getattr(base, t.field)[t.joint] for t in terms.terms}
    for joint in (0, 1):
        parts = [_motor_rows(rate, base, joint) for rate in rates]
        a = np.concatenate([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        solution = np.linalg.lstsq(a, y, rcond=None)[0]
        for field, value in zip(("J", "B", "K"), solution, strict=True):
            _take(values, wanted, field, joint, value)
    plant = with_values(base, values)
    parts = [_link_rows(rate, plant) for rate in rates]
    a = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    pi = np.linalg.lstsq(a, y, rcond=None)[0]
    lc, l1 = plant.lc, plant.l[0]
    m2 = pi[2] / lc[1]
    m1 = (pi[3] - m2 * l1) / lc[0]
    inertia2 = pi[1] - m2 * lc[1] ** 2
    inertia1 = pi[0] - m1 * lc[0] ** 2 - m2 * l1**2
    for field, joint, value in (("m", 0, m1), ("m", 1, m2), ("I", 0, inertia1),
                                ("I", 1, inertia2), ("b", 0, pi[4]), ("b", 1, pi[5]),
                                ("c", 0, pi[6]), ("c", 1, pi[7])):
        _take(values, wanted, field, joint, value)
    return with_values(base, values)


def _take(values, wanted, field, joint, value) -> None:
    """Set a fitted term when the regression gave a physical value (within 2.5x)."""
    key = (field, joint)
    if key in wanted and np.isfinite(value) and value > 0.0:
        current = values[key]
        if current == 0.0 or 0.4 < value / current < 2.5:
            values[key] = float(value)
