"""What a real controller measures: encoder counts, estimated speeds, noise.

A real flexible-joint arm reads quantised encoder counts, estimates speed from them
with a filtered difference (and its lag), and may see noise. :class:`SensorSettings`
describes that, and every closed loop of the package (the per-step loop on either
plant, the batched twin) applies it the same way, at each control period ``k``, on
the true state:

1. angles with noise: ``a = q + n_k`` (link) and ``b = qm + m_k`` (motor), with ``n_k``
   and ``m_k`` white, normal, drawn once per run from ``noise_seed``
   (:func:`noise_samples`);
2. quantisation to whole counts: ``Q(a) = Δ round(a / Δ)`` with
   ``Δ = 2π / counts_per_rev``;
3. speed by a first-order filtered backward difference of the quantised link angle,
   ``v_k = α v_k-1 + (1 - α) (Q_k - Q_k-1) / T``, ``α = exp(-2π f_c T)``, starting
   from ``v = 0`` with ``Q_-1 = Q_0`` (every scenario starts at rest); its
   transfer function is ``H(z) = (1 - α)(1 - z⁻¹) / (T (1 - α z⁻¹))``;
4. the measurement ``(Q(a), v)`` then enters the delay line (transport delay),
   and the controller sees it.

``ideal`` (the paper's procedure and the default everywhere) measures the exact
angles and speeds: nothing above happens, bit for bit the loop as before.

``realistic`` is a representative sensor set of such an arm, stated here with the
reasoning behind each number (it is a choice, not a product's datasheet):

- links: an absolute encoder of 17 bits per turn, ``2¹⁷ = 131072`` counts
  (``Δ = 4.8e-5`` rad): the resolution class of the absolute encoders servo drives
  ship with;
- motors: an incremental encoder of 4096 lines read in quadrature, 4 counts per
  line (both edges of both channels), ``16384`` counts per turn (``Δ = 3.8e-4`` rad
  of the rotor, ``7.7e-6`` rad at the link through the 1:50 gear);
- speed filter cut-off 100 Hz: a tenth of the 1 kHz control rate, two decades above
  the arm's flexible mode near 10 rad/s (so its 1.6 ms lag costs under 1° of phase
  there), and enough to bring the difference of one link count per period,
  ``Δ / T = 0.048`` rad/s, down by about a factor of two;
- no added noise (an encoder's error is its quantisation).

Pure numpy; no MuJoCo, no files.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["SensorSettings", "IDEAL", "REALISTIC", "SENSOR_PRESETS", "sensor_settings",
           "load_sensors", "noise_samples", "quantise", "filter_coefficient",
           "measure_run", "speed_filter_response", "SensorReader"]


def _optional_count(owner: str, name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 2:
        raise ValueError(f"{owner}.{name} = {value!r}: give a whole number of counts per "
                         "revolution >= 2, or null for an exact angle")
    return int(value)


def _non_negative(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{owner}.{name} = {value!r}: not a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} = {value!r}: not a number") from None
    if not (math.isfinite(number) and number >= 0.0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be finite and >= 0")
    return number


@dataclasses.dataclass(frozen=True)
class SensorSettings:
    """How the controller measures the arm (see the module docstring).

    Attributes
    ----------
    name : str
        A label for records (``"ideal"``, ``"realistic"``, a file's stem).
    link_counts_per_rev : int or None
        Link encoder counts per revolution; None: the exact angle.
    motor_counts_per_rev : int or None
        Motor encoder counts per revolution (of the rotor); None: the exact angle.
    speed_cutoff_hz : float or None
        Cut-off of the filtered difference that estimates the link speed, Hz;
        None: the exact speed.
    link_noise_rad : float
        Standard deviation of white noise on the link angles, rad.
    motor_noise_rad : float
        Standard deviation of white noise on the rotor angles, rad.
    noise_seed : int
        Seed of the noise (the same seed, the same run, bit for bit).
    """

    name: str = "ideal"
    link_counts_per_rev: int | None = None
    motor_counts_per_rev: int | None = None
    speed_cutoff_hz: float | None = None
    link_noise_rad: float = 0.0
    motor_noise_rad: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        owner = "SensorSettings"
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"{owner}.name = {self.name!r}: give a non-empty label")
        object.__setattr__(self, "link_counts_per_rev",
                           _optional_count(owner, "link_counts_per_rev",
                                           self.link_counts_per_rev))
        object.__setattr__(self, "motor_counts_per_rev",
                           _optional_count(owner, "motor_counts_per_rev",
                                           self.motor_counts_per_rev))
        if self.speed_cutoff_hz is not None:
            cutoff = _non_negative(owner, "speed_cutoff_hz", self.speed_cutoff_hz)
            if not cutoff > 0.0:
                raise ValueError(f"{owner}.speed_cutoff_hz = {cutoff!r}: must be > 0 Hz, or "
                                 "null for the exact speed")
            object.__setattr__(self, "speed_cutoff_hz", cutoff)
        for name in ("link_noise_rad", "motor_noise_rad"):
            object.__setattr__(self, name, _non_negative(owner, name, getattr(self, name)))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"{owner}.noise_seed = {seed!r}: give a whole number >= 0")
        object.__setattr__(self, "noise_seed", int(seed))

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the exact state (nothing is applied)."""
        return (self.link_counts_per_rev is None and self.motor_counts_per_rev is None
                and self.speed_cutoff_hz is None and self.link_noise_rad == 0.0
                and self.motor_noise_rad == 0.0)

    @property
    def noisy(self) -> bool:
        """Whether noise is added."""
        return self.link_noise_rad > 0.0 or self.motor_noise_rad > 0.0

    def with_seed(self, seed: int) -> SensorSettings:
        """Return a copy with another noise seed."""
        return dataclasses.replace(self, noise_seed=seed)

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict (the sensor-file form)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, name: str = "file") -> SensorSettings:
        """Return the settings of a sensor file's JSON object; unknown keys are refused."""
        if not isinstance(data, Mapping):
            raise ValueError(f"a sensor file holds a JSON object of {', '.join(_FIELDS)}, "
                             f"not a {type(data).__name__}")
        unknown = sorted(set(data) - set(_FIELDS))
        if unknown:
            raise ValueError(f"unknown sensor setting(s) {', '.join(unknown)}; known: "
                             f"{', '.join(_FIELDS)}")
        return cls(**{"name": name, **dict(data)})


_FIELDS = tuple(f.name for f in dataclasses.fields(SensorSettings))

IDEAL = SensorSettings()
"""The exact state, as the paper's procedure and the first release measured it."""

REALISTIC = SensorSettings(
    name="realistic",
    link_counts_per_rev=2**17,  # 17-bit absolute encoder per link
    motor_counts_per_rev=4 * 4096,  # 4096 lines in quadrature
    speed_cutoff_hz=100.0,  # Hz: a tenth of the 1 kHz control rate
)
"""A representative sensor set (the module docstring says why each number)."""

SENSOR_PRESETS = {"ideal": IDEAL, "realistic": REALISTIC}
"""Presets by name (the ``--sensors`` choices besides a file)."""


def load_sensors(path: str | pathlib.Path) -> SensorSettings:
    """Return the sensor settings of a JSON file (the fields of :class:`SensorSettings`).

    Raises
    ------
    ValueError
        Naming the file and what is wrong with it.
    """
    path = pathlib.Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot read the sensor file ({error})") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None
    try:
        return SensorSettings.from_dict(data, name=path.stem)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def sensor_settings(choice: str | SensorSettings | None, *, noise_seed: int | None = None
                    ) -> SensorSettings:
    """Return the settings a command line asks for: a preset name or a JSON file.

    Parameters
    ----------
    choice : str, SensorSettings or None
        ``"ideal"``, ``"realistic"``, a path to a sensor file, settings as they are,
        or None (ideal).
    noise_seed : int, optional
        Overrides the settings' noise seed.

    Returns
    -------
    SensorSettings
    """
    if choice is None:
        settings = IDEAL
    elif isinstance(choice, SensorSettings):
        settings = choice
    elif choice in SENSOR_PRESETS:
        settings = SENSOR_PRESETS[choice]
    else:
        settings = load_sensors(choice)
    return settings if noise_seed is None else settings.with_seed(noise_seed)


def quantise(angle: Any, counts_per_rev: int | None) -> np.ndarray:
    """Return angles rounded to whole encoder counts, ``Δ round(a / Δ)``, rad.

    Parameters
    ----------
    angle : array_like
        Angles, rad.
    counts_per_rev : int or None
        Counts per revolution; None returns the angles unchanged.

    Returns
    -------
    ndarray
    """
    angle = np.asarray(angle, dtype=float)
    if counts_per_rev is None:
        return angle
    step = 2.0 * math.pi / counts_per_rev
    return step * np.round(angle / step)


def filter_coefficient(cutoff_hz: float, period_s: float) -> float:
    """Return ``α = exp(-2π f_c T)`` of the first-order speed filter."""
    return math.exp(-2.0 * math.pi * cutoff_hz * period_s)


def noise_samples(settings: SensorSettings, samples: int) -> np.ndarray:
    """Return the run's angle noise, ``(samples, 4)`` rad: link 1, link 2, rotor 1, rotor 2.

    Drawn from ``numpy.random.default_rng(settings.noise_seed)``; zeros without noise.
    """
    noise = np.zeros((samples, 4))
    if settings.noisy:
        draws = np.random.default_rng(settings.noise_seed).standard_normal((samples, 4))
        noise[:, 0:2] = settings.link_noise_rad * draws[:, 0:2]
        noise[:, 2:4] = settings.motor_noise_rad * draws[:, 2:4]
    return noise


def measure_run(settings: SensorSettings, q: Any, qm: Any, period_s: float,
                noise: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Return what the sensors read along a whole run of true angles (the reference path).

    Parameters
    ----------
    settings : SensorSettings
        The sensors.
    q, qm : array_like, shape (N + 1, 2)
        True link and rotor angles at the samples, rad.
    period_s : float
        Control period ``T``, s.
    noise : ndarray, shape (N + 1, 4), optional
        The run's noise (default :func:`noise_samples` of ``settings``).

    Returns
    -------
    dict of str to ndarray
        ``q`` and ``qm`` (measured angles, rad) and ``dq`` (estimated link speed, rad/s),
        each ``(N + 1, 2)``. For ideal sensors ``dq`` is NaN: the loop uses the true speed.
    """
    q = np.asarray(q, dtype=float)
    qm = np.asarray(qm, dtype=float)
    noise = noise_samples(settings, q.shape[0]) if noise is None else noise
    link = quantise(q + noise[:, 0:2], settings.link_counts_per_rev)
    motor = quantise(qm + noise[:, 2:4], settings.motor_counts_per_rev)
    speed = np.full_like(link, np.nan)
    if settings.speed_cutoff_hz is not None:
        alpha = filter_coefficient(settings.speed_cutoff_hz, period_s)
        previous_angle, previous_speed = link[0], np.zeros(2)
        for k in range(link.shape[0]):
            previous_speed = (alpha * previous_speed
                              + (1.0 - alpha) * (link[k] - previous_angle) / period_s)
            speed[k] = previous_speed
            previous_angle = link[k]
    return {"q": link, "qm": motor, "dq": speed}


def speed_filter_response(cutoff_hz: float, period_s: float, omega_rad_s: float
                          ) -> tuple[float, float]:
    """Return the gain and phase (rad) of the speed estimate relative to the true speed.

    For ``q = sin ωt`` sampled at ``T``, the filter's output against the true speed
    ``ω cos ωt``: ``H(e^{jωT}) / (jω)`` (closed form of the module docstring).

    Returns
    -------
    gain : float
        Amplitude ratio.
    phase : float
        Phase of the estimate minus that of the true speed, rad (negative: lag).
    """
    alpha = filter_coefficient(cutoff_hz, period_s)
    z = np.exp(1j * omega_rad_s * period_s)
    response = (1.0 - alpha) * (1.0 - 1.0 / z) / (period_s * (1.0 - alpha / z))
    relative = response / (1j * omega_rad_s)
    return float(abs(relative)), float(np.angle(relative))


class SensorReader:
    """The sensors of one run, read one control period after another (the per-step loop).

    Parameters
    ----------
    settings : SensorSettings
        The sensors.
    period_s : float
        Control period, s.
    samples : int
        Samples of the run (``N + 1``): the noise is drawn for all of them at once.

    Notes
    -----
    :meth:`read` must be called for ``k = 0, 1, ...`` in order: the speed filter keeps
    the previous reading.
    """

    __slots__ = ("settings", "period_s", "_noise", "_alpha", "_angle", "_speed")

    def __init__(self, settings: SensorSettings, period_s: float, samples: int) -> None:
        self.settings = settings
        self.period_s = float(period_s)
        self._noise = noise_samples(settings, samples)
        self._alpha = (None if settings.speed_cutoff_hz is None
                       else filter_coefficient(settings.speed_cutoff_hz, self.period_s))
        self._angle: np.ndarray | None = None
        self._speed = np.zeros(2)

    def read(self, k: int, x: np.ndarray) -> np.ndarray:
        """Return the measured state at sample ``k`` of the true state ``x``, ``(..., 10)``.

        The angles (and, with a speed filter, the link speeds) are replaced by what the
        sensors read; the other entries are the true ones (no controller uses them). A
        batch of states ``(B, 10)`` is B runs read at once, each with its own filter and
        all with the same noise (the numpy twin).
        """
        settings = self.settings
        measured = np.array(x, dtype=float)
        noise = self._noise[k]
        measured[..., 0:2] = quantise(measured[..., 0:2] + noise[0:2],
                                      settings.link_counts_per_rev)
        measured[..., 2:4] = quantise(measured[..., 2:4] + noise[2:4],
                                      settings.motor_counts_per_rev)
        if self._alpha is not None:
            angle = measured[..., 0:2]
            previous = angle if self._angle is None else self._angle
            self._speed = (self._alpha * self._speed
                           + (1.0 - self._alpha) * (angle - previous) / self.period_s)
            self._angle = angle.copy()
            measured[..., 4:6] = self._speed
        return measured
