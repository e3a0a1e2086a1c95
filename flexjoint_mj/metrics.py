"""Performance measures of closed-loop runs: MRSE, step-response figures, voltages, oscillation.

The array functions are pure numpy and batch-friendly: signals have shape
``(..., N + 1, 2)`` (leading batch axes, then the ``N + 1`` samples, then the
two joints), sample times have shape ``(N + 1,)`` and are shared by the batch,
and results keep the leading axes. The batched closed-loop simulator and
:func:`compute_metrics` (for one :class:`~flexjoint_mj.trajectory.Trajectory`)
both go through :func:`metric_arrays`, so every path computes the same numbers.

A run that diverged carries NaN samples; every measure of it is then NaN, never
an average over the samples that happen to be finite.

Definitions used throughout (per joint, ``e = q_ref - q``):

- *set point*: the reference is the same value at every sample of the run
  (:func:`is_set_point`); the ``setpoint`` scenario is one, with or without a
  disturbance or a delay (the reference is never delayed), ``tracking`` and ``sine``
  are not;
- *step*: ``Δ = q_ref(t_N) - q(t_0)``, from the initial angle to the final
  reference value;
- *overshoot* (set points only): ``max(0, max_k sign(Δ) * (q_k - q_ref(t_N)))`` in
  rad, and as a percentage of ``|Δ|``; NaN when ``Δ = 0`` and when the reference is
  not a set point, where going past the final value is the planned motion, not an
  overshoot;
- *settling time* (set points only): the earliest sample time ``t_s`` after which
  ``|e| <= 0.02 |Δ|`` at every remaining sample (2 % band), provided the run goes on
  inside the band for at least the steady-state window (1 s) after ``t_s``; NaN when
  the run never reaches the band, leaves it again, ends outside it, ends less than the
  window after entering it for good, ``Δ = 0``, or the reference is not a set point;
- *steady-state error*: mean of ``|e|`` over the samples of the last second,
  ``t_k >= t_N - 1 s``;
- *peak* and *RMS voltage*: over the ``N`` held control periods (rows ``0 .. N-1``,
  the last row only repeats the one before), so the RMS is the exact time-RMS of
  the piecewise-constant voltage;
- *oscillation*: the number of sign changes of the velocity error
  ``dq_ref - dq`` with a dead band of 0.01 rad/s, and of the voltage with a dead
  band of 0.1 V: a change counts when the signal goes from above ``+band`` to
  below ``-band`` or back, values inside the band keep the previous sign. The
  band keeps numerical chatter about zero (e.g. the smoothed Coulomb friction's
  slow creep) from counting as oscillation.

The two step-response figures follow the textbook ones (K. Ogata, *Modern Control
Engineering*, 5th ed., Prentice Hall 2010, section 5-3, "Definitions of transient-
response specifications"): the maximum overshoot is the peak of the response to a
step measured past its final value, as a percentage of the step; the settling time
is "the time required for the response curve to reach and stay within a range about
the final value" of a given percentage (2 %). Both are defined for a step, hence for
set points only here. Two choices make them computable on a finite, sampled run and
consistent with the steady-state error:

- the band is about the set point ``q_ref(t_N)``, not about the response's own final
  value ``q(∞)`` (which a finite run cannot know): a response that settles with an
  offset larger than the band has no settling time, rather than one that hides the
  offset;
- "stay within" is checked over the rest of the run, which must last at least the
  steady-state window: whenever a settling time is reported, every sample of that
  window is inside the band, so the steady-state error is at most the band. (A 0.5 s
  run cannot show that its error stays in the band; it reports none.)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from flexjoint_mj.jsonutil import json_number

__all__ = [
    "MetricSettings",
    "Metrics",
    "mrse",
    "max_abs_error",
    "is_set_point",
    "overshoot",
    "settling_time",
    "steady_state_error",
    "peak_voltage",
    "rms_voltage",
    "sign_changes",
    "total_variation",
    "metric_arrays",
    "compute_metrics",
]


@dataclasses.dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the metrics that are not fixed by their definition.

    Attributes
    ----------
    band_fraction : float
        Settling band as a fraction of the step (default 0.02, the usual 2 %).
    steady_window_s : float
        Length of the final window of the steady-state error, s (default 1 s).
    rate_dead_band : float
        Dead band of the velocity-error sign changes, rad/s (default 0.01).
    voltage_dead_band : float
        Dead band of the voltage sign changes, V (default 0.1, a quarter of a
        percent of the 40 V limit).
    """

    band_fraction: float = 0.02
    steady_window_s: float = 1.0  # s
    rate_dead_band: float = 1e-2  # rad/s
    voltage_dead_band: float = 0.1  # V

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"MetricSettings.{field.name} = {value!r}: not a number") from None
            if not (math.isfinite(number) and number > 0.0):
                raise ValueError(
                    f"MetricSettings.{field.name} = {value!r}: must be finite and > 0"
                )
            object.__setattr__(self, field.name, number)


def _signal(name: str, value) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim < 2 or array.shape[-1] != 2 or array.shape[-2] < 2:
        raise ValueError(
            f"{name} has shape {array.shape}; expected (..., N + 1, 2) with at least two samples"
        )
    return array


def _times(time_s, samples: int) -> np.ndarray:
    time_s = np.asarray(time_s, dtype=float)
    if time_s.shape != (samples,):
        raise ValueError(
            f"time_s has shape {time_s.shape}; expected ({samples},), one time per sample"
        )
    return time_s


def _any_nan(signal: np.ndarray) -> np.ndarray:
    return np.isnan(signal).any(axis=-2)


def mrse(error):
    """Return the mean root squared error of eq. (22) over all samples, rad.

    ``MRSE = mean_k sqrt(e1(k)² + e2(k)²)``, the mean taken over all ``N + 1``
    samples.

    Parameters
    ----------
    error : array_like, shape (..., N + 1, 2)
        Tracking errors ``q_ref - q`` of both joints, rad.

    Returns
    -------
    ndarray, shape (...)
        The MRSE of each run, rad; NaN if a sample is NaN.
    """
    error = _signal("error", error)
    return np.mean(np.hypot(error[..., 0], error[..., 1]), axis=-1)


def max_abs_error(error):
    """Return the largest absolute error of each joint, rad.

    Parameters
    ----------
    error : array_like, shape (..., N + 1, 2)
        Tracking errors, rad.

    Returns
    -------
    ndarray, shape (..., 2)
        ``max_k |e(k)|`` per joint; NaN if a sample is NaN.
    """
    error = _signal("error", error)
    return np.max(np.abs(error), axis=-2)


def is_set_point(q_ref):
    """Return, per joint, whether the reference holds one value over the whole run.

    Parameters
    ----------
    q_ref : array_like, shape (..., N + 1, 2)
        Reference angles, rad.

    Returns
    -------
    ndarray of bool, shape (..., 2)
        True where every sample equals the last one (exactly: a set point is a
        constant, not a slow move); False where a sample is NaN.
    """
    q_ref = _signal("q_ref", q_ref)
    return np.all(q_ref == q_ref[..., -1:, :], axis=-2)


def overshoot(q, step):
    """Return the overshoot of each joint past its final reference value, rad and %.

    Parameters
    ----------
    q : array_like, shape (..., N + 1, 2)
        Link angles, rad.
    step : tuple of array_like
        ``(q_initial, q_final)``, each of shape (..., 2): the initial angle and the
        final reference value, rad.

    Returns
    -------
    overshoot_rad : ndarray, shape (..., 2)
        ``max(0, max_k sign(Δ) (q_k - q_final))`` with ``Δ = q_final - q_initial``,
        rad; NaN where ``Δ = 0`` or a sample is NaN.
    overshoot_pct : ndarray, shape (..., 2)
        The same as a percentage of ``|Δ|``.
    """
    q = _signal("q", q)
    q_initial, q_final = (np.asarray(part, dtype=float) for part in step)
    delta = q_final - q_initial
    direction = np.sign(delta)[..., None, :]
    beyond = np.max(direction * (q - q_final[..., None, :]), axis=-2)
    with np.errstate(invalid="ignore", divide="ignore"):
        amount = np.where(delta != 0.0, np.maximum(beyond, 0.0), np.nan)
        # np.maximum keeps NaN, so a diverged run stays NaN.
        amount = np.where(np.isnan(beyond), np.nan, amount)
        percent = 100.0 * amount / np.abs(delta)
    return amount, percent


def settling_time(time_s, error, step_size, band_fraction=0.02, hold_s=0.0):
    """Return the time after which each joint's error stays inside the settling band, s.

    Parameters
    ----------
    time_s : array_like, shape (N + 1,)
        Sample times, s.
    error : array_like, shape (..., N + 1, 2)
        Tracking errors, rad.
    step_size : array_like, shape (..., 2)
        Size of the step ``Δ``, rad; the band is ``band_fraction * |Δ|``.
    band_fraction : float
        Band as a fraction of the step (default 0.02).
    hold_s : float
        How long the run must go on inside the band after ``t_j`` for the error to
        count as staying there, s (>= 0; :func:`metric_arrays` passes the
        steady-state window).

    Returns
    -------
    ndarray, shape (..., 2)
        The earliest sample time ``t_j`` with ``|e_k| <= band`` for every
        ``k >= j``, s; NaN if the last sample is outside the band, the run ends less
        than ``hold_s`` after ``t_j``, ``Δ = 0``, or a sample is NaN.
    """
    if not (math.isfinite(hold_s) and hold_s >= 0.0):
        raise ValueError(f"hold_s = {hold_s!r}: the settling hold must be >= 0 s")
    error = _signal("error", error)
    time_s = _times(time_s, error.shape[-2])
    band = band_fraction * np.abs(np.asarray(step_size, dtype=float))
    # A NaN error compares False, so it counts as outside the band.
    outside = ~(np.abs(error) <= band[..., None, :])
    samples = error.shape[-2]
    index = np.arange(samples)[:, None]
    first_settled = np.max(np.where(outside, index, -1), axis=-2) + 1
    entered_s = time_s[np.minimum(first_settled, samples - 1)]
    # The tolerance keeps a hold of exactly the window (t_N - 1 s) from failing on the
    # rounding of the sample times.
    held = time_s[-1] - entered_s >= hold_s * (1.0 - 1e-9)
    settled = (first_settled < samples) & (band > 0.0) & held
    return np.where(settled, entered_s, np.nan)


def steady_state_error(time_s, error, window_s=1.0):
    """Return the mean absolute error of each joint over the final window, rad.

    Parameters
    ----------
    time_s : array_like, shape (N + 1,)
        Sample times, s.
    error : array_like, shape (..., N + 1, 2)
        Tracking errors, rad.
    window_s : float
        Window length, s (> 0); the samples with ``t_k >= t_N - window_s`` count
        (to 1e-9 relative, so that the sample at exactly ``t_N - window_s`` is in).

    Returns
    -------
    ndarray, shape (..., 2)
        ``mean |e_k|`` over the window; NaN if a sample is NaN.
    """
    error = _signal("error", error)
    time_s = _times(time_s, error.shape[-2])
    if not (math.isfinite(window_s) and window_s > 0.0):
        raise ValueError(f"window_s = {window_s!r}: the steady-state window must be > 0 s")
    in_window = time_s >= time_s[-1] - window_s * (1.0 + 1e-9)
    return np.mean(np.abs(error[..., in_window, :]), axis=-2)


def _held_periods(voltage) -> np.ndarray:
    voltage = _signal("voltage", voltage)
    return voltage[..., :-1, :]


def peak_voltage(voltage):
    """Return the largest absolute voltage of each motor over the held periods, V.

    Parameters
    ----------
    voltage : array_like, shape (..., N + 1, 2)
        Voltage over each control period (last row a repeat), V.

    Returns
    -------
    ndarray, shape (..., 2)
        ``max |u|`` over rows ``0 .. N-1``; NaN if one is NaN.
    """
    return np.max(np.abs(_held_periods(voltage)), axis=-2)


def rms_voltage(voltage):
    """Return the time-RMS voltage of each motor, V.

    Parameters
    ----------
    voltage : array_like, shape (..., N + 1, 2)
        Voltage over each control period (last row a repeat), V.

    Returns
    -------
    ndarray, shape (..., 2)
        ``sqrt(mean u²)`` over rows ``0 .. N-1`` (equal periods, so this is the RMS
        over time of the held voltage); NaN if one is NaN.
    """
    held = _held_periods(voltage)
    return np.sqrt(np.mean(held * held, axis=-2))


def total_variation(voltage):
    """Return the total variation of each motor's held voltage, ``sum_k |u_k - u_k-1|``, V.

    Parameters
    ----------
    voltage : array_like, shape (..., N + 1, 2)
        Voltage over each control period (last row a repeat), V.

    Returns
    -------
    ndarray, shape (..., 2)
        The sum over the ``N`` held periods of the change from one to the next; NaN
        if one is NaN.
    """
    held = _held_periods(voltage)
    return np.sum(np.abs(np.diff(held, axis=-2)), axis=-2)


def sign_changes(signal, dead_band):
    """Return how many times each joint's signal changes sign, with a dead band.

    The signal is read as +1 above ``+dead_band``, -1 below ``-dead_band`` and
    "unchanged" in between; a change is a move from +1 to -1 or back.

    Parameters
    ----------
    signal : array_like, shape (..., N + 1, 2)
        The signal (any unit).
    dead_band : float
        Half-width of the band around zero, in the signal's unit (> 0).

    Returns
    -------
    ndarray of float, shape (..., 2)
        The number of sign changes (whole numbers); NaN if a sample is NaN.
    """
    signal = _signal("signal", signal)
    if not (math.isfinite(dead_band) and dead_band > 0.0):
        raise ValueError(f"dead_band = {dead_band!r}: must be finite and > 0")
    sign = np.where(signal > dead_band, 1, 0) - np.where(signal < -dead_band, 1, 0)
    samples = signal.shape[-2]
    index = np.where(sign != 0, np.arange(samples)[:, None], -1)
    # Carry the last decided sign forward across the dead band.
    last_decided = np.maximum.accumulate(index, axis=-2)
    held = np.take_along_axis(sign, np.maximum(last_decided, 0), axis=-2)
    held = np.where(last_decided >= 0, held, 0)
    changes = np.sum(held[..., 1:, :] * held[..., :-1, :] < 0, axis=-2)
    return np.where(_any_nan(signal), np.nan, changes.astype(float))


def metric_arrays(time_s, q_ref, dq_ref, q, dq, voltage, settings=None) -> dict[str, np.ndarray]:
    """Return every metric of a batch of runs as arrays keyed by metric name.

    Parameters
    ----------
    time_s : array_like, shape (N + 1,)
        Sample times, s.
    q_ref, dq_ref : array_like, shape (..., N + 1, 2)
        Reference angles (rad) and velocities (rad/s).
    q, dq : array_like, shape (..., N + 1, 2)
        Link angles (rad) and velocities (rad/s).
    voltage : array_like, shape (..., N + 1, 2)
        Voltage applied to the plant over each control period (last row a
        repeat), V.
    settings : MetricSettings, optional
        Thresholds; default ``MetricSettings()``.

    Returns
    -------
    dict of str to ndarray
        ``mrse`` (...), and per joint (..., 2): ``max_abs_error``, ``overshoot``
        (%) and ``overshoot_rad`` (NaN unless a set point), ``settling_time_s``
        (likewise), ``steady_state_error``,
        ``peak_voltage``, ``rms_voltage``, ``oscillation`` (velocity-error sign
        changes) and ``voltage_sign_changes``. The module docstring defines each.
    """
    settings = MetricSettings() if settings is None else settings
    q_ref, dq_ref = _signal("q_ref", q_ref), _signal("dq_ref", dq_ref)
    q, dq = _signal("q", q), _signal("dq", dq)
    error = q_ref - q
    q_initial, q_final = q[..., 0, :], q_ref[..., -1, :]
    overshoot_rad, overshoot_pct = overshoot(q, (q_initial, q_final))
    settling_s = settling_time(time_s, error, q_final - q_initial, settings.band_fraction,
                               hold_s=settings.steady_window_s)
    # Step-response figures: not applicable to a moving reference.
    step = is_set_point(q_ref)
    return {
        "mrse": mrse(error),
        "max_abs_error": max_abs_error(error),
        "overshoot": np.where(step, overshoot_pct, np.nan),
        "overshoot_rad": np.where(step, overshoot_rad, np.nan),
        "settling_time_s": np.where(step, settling_s, np.nan),
        "steady_state_error": steady_state_error(time_s, error, settings.steady_window_s),
        "peak_voltage": peak_voltage(voltage),
        "rms_voltage": rms_voltage(voltage),
        "oscillation": sign_changes(dq_ref - dq, settings.rate_dead_band),
        "voltage_sign_changes": sign_changes(voltage, settings.voltage_dead_band),
    }


def _pair(values) -> tuple[float, float]:
    return (float(values[0]), float(values[1]))


@dataclasses.dataclass(frozen=True)
class Metrics:
    """The metrics of one run (see the module docstring for each definition).

    Attributes
    ----------
    mrse : float
        Eq. (22) over the N + 1 samples, rad.
    max_abs_error : tuple of float
        Per joint, rad.
    overshoot : tuple of float
        Per joint, % of the step (NaN unless the reference is a set point).
    overshoot_rad : tuple of float
        Per joint, rad (likewise).
    settling_time_s : tuple of float
        Per joint, s (2 % band held to the end, for at least the steady-state window;
        NaN when it does not settle within the run or the reference is not a set
        point).
    steady_state_error : tuple of float
        Per joint, mean |e| over the last second, rad.
    peak_voltage, rms_voltage : tuple of float
        Per motor, applied voltage, V.
    oscillation : tuple of float
        Per joint, sign changes of the velocity error (dead band 0.01 rad/s).
    voltage_sign_changes : tuple of float
        Per motor, sign changes of the applied voltage (dead band 0.1 V).
    diverged : bool
        The run stopped early; every other value is then NaN.
    set_point : tuple of bool
        Per joint, whether the reference is a set point (:func:`is_set_point`), so
        that overshoot and settling time apply.
    """

    mrse: float
    max_abs_error: tuple[float, float]
    overshoot: tuple[float, float]
    overshoot_rad: tuple[float, float]
    settling_time_s: tuple[float, float]
    steady_state_error: tuple[float, float]
    peak_voltage: tuple[float, float]
    rms_voltage: tuple[float, float]
    oscillation: tuple[float, float]
    voltage_sign_changes: tuple[float, float]
    diverged: bool = False
    set_point: tuple[bool, bool] = (True, True)

    def to_dict(self) -> dict[str, Any]:
        """Return the metrics as a JSON-ready dict; NaN and infinities become None."""
        result: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, tuple) and all(isinstance(v, bool) for v in value):
                result[field.name] = list(value)
            elif isinstance(value, tuple):
                result[field.name] = [json_number(v) for v in value]
            elif isinstance(value, bool):
                result[field.name] = value
            else:
                result[field.name] = json_number(value)
        return result


def compute_metrics(trajectory, settings=None) -> Metrics:
    """Return the metrics of one closed-loop run.

    Parameters
    ----------
    trajectory : Trajectory
        The run's record; its applied ``voltage`` is used.
    settings : MetricSettings, optional
        Thresholds; default ``MetricSettings()``.

    Returns
    -------
    Metrics
        The run's metrics, computed by :func:`metric_arrays`.
    """
    arrays = metric_arrays(trajectory.time_s, trajectory.q_ref, trajectory.dq_ref,
                           trajectory.q, trajectory.dq, trajectory.voltage, settings)
    values: dict[str, Any] = {name: (float(value) if value.ndim == 0 else _pair(value))
              for name, value in arrays.items()}
    step = is_set_point(trajectory.q_ref)
    return Metrics(diverged=bool(trajectory.diverged),
                   set_point=(bool(step[0]), bool(step[1])), **values)
