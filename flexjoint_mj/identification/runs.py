"""Recorded runs: read a run file and check it before any identification work.

A run file (``simulate --save`` writes them; a real arm's logger can write the same)
holds, per sample ``t_k``, the voltage applied over the period that starts there,
the link and rotor angles as the sensors gave them, and optionally the armature
currents (docs/file-formats.md, run files):

========== ========= ==========================================
channel    shape     content
========== ========= ==========================================
time_s     (N+1,)    sample times, s, uniformly spaced
voltage    (N+1, 2)  applied voltage (after saturation), V
q_measured (N+1, 2)  link angles as measured, rad
qm_measured (N+1, 2) rotor angles as measured, rad
current    (N+1, 2)  armature currents, A (optional)
========== ========= ==========================================

``.npz`` holds them under these names; ``.csv`` as columns ``time_s, voltage1,
voltage2, q_measured1, ..., current2`` (other columns are ignored, lines starting with
``#`` are comments). Every refusal is a :class:`RunError` naming the run and the
channel, in one line.
"""

from __future__ import annotations

import dataclasses
import pathlib
import zipfile

import numpy as np

__all__ = ["RunData", "RunError", "read_run", "check_run", "RUN_LIMITS", "RunLimits"]

_PAIRS = ("voltage", "q_measured", "qm_measured", "current")
_REQUIRED = ("time_s", "voltage", "q_measured", "qm_measured")


class RunError(ValueError):
    """A run file that cannot be used, with the run and the channel in its message."""


@dataclasses.dataclass(frozen=True)
class RunLimits:
    """What a run must satisfy to be identified from.

    Attributes
    ----------
    max_period_s : float
        Coarsest sample period accepted, s. The armature's time constant is about
        0.6 ms and a rotor's mechanical one a few ms (docs/model.md): sampled more
        coarsely than 2 ms, the replay's zero-order hold of the voltage no longer
        describes what the motor received between samples.
    min_duration_s : float
        Shortest run, s: the slowest dynamics the fit needs (the link's swing with
        friction, a few tenths of a second) must be seen several times over.
    uniform_tolerance : float
        Largest deviation of a sample interval from the median, relative.
    max_saturated_s : float
        Longest stretch with a motor's voltage at its limit, s. A driver in
        saturation for long may not deliver the voltage logged (current limits,
        foldback), and such a stretch carries little information anyway.
    """

    max_period_s: float = 2e-3  # s
    min_duration_s: float = 2.0  # s
    uniform_tolerance: float = 1e-6
    max_saturated_s: float = 0.25  # s


RUN_LIMITS = RunLimits()


@dataclasses.dataclass(frozen=True, eq=False)
class RunData:
    """One recorded run, checked.

    Attributes
    ----------
    name : str
        The run's file name (for messages and reports).
    time_s : ndarray, shape (N + 1,)
        Sample times, s.
    voltage : ndarray, shape (N + 1, 2)
        Voltage applied over each period, V.
    q_measured, qm_measured : ndarray, shape (N + 1, 2)
        Measured link and rotor angles, rad.
    current : ndarray, shape (N + 1, 2), or None
        Measured armature currents, A.
    """

    name: str
    time_s: np.ndarray
    voltage: np.ndarray
    q_measured: np.ndarray
    qm_measured: np.ndarray
    current: np.ndarray | None = None

    @property
    def period_s(self) -> float:
        """The sample period, s."""
        return float((self.time_s[-1] - self.time_s[0]) / (self.time_s.shape[0] - 1))

    @property
    def duration_s(self) -> float:
        """The run's length, s."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def samples(self) -> int:
        """The number of samples ``N + 1``."""
        return int(self.time_s.shape[0])


def _read_npz(path: pathlib.Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: np.asarray(data[name]) for name in data.files
                    if name in _REQUIRED or name == "current"}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise RunError(f"run {path}: cannot read it as .npz ({error})") from None


def _read_csv(path: pathlib.Path) -> dict[str, np.ndarray]:
    try:
        lines = [line for line in path.read_text(encoding="utf-8").splitlines()
                 if line.strip() and not line.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as error:
        raise RunError(f"run {path}: cannot read it ({error})") from None
    if not lines:
        raise RunError(f"run {path}: channel time_s: the file holds no rows")
    names = [name.strip() for name in lines[0].split(",")]
    try:
        table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]],
                         dtype=float).reshape(len(lines) - 1, len(names))
    except ValueError:
        raise RunError(f"run {path}: a row is not {len(names)} numbers separated by commas"
                       ) from None
    columns = {name: table[:, i] for i, name in enumerate(names)}
    out = {}
    if "time_s" in columns:
        out["time_s"] = columns["time_s"]
    for channel in _PAIRS:
        wanted = (f"{channel}1", f"{channel}2")
        if all(name in columns for name in wanted):
            out[channel] = np.stack([columns[name] for name in wanted], axis=-1)
        elif any(name in columns for name in wanted):
            missing = next(name for name in wanted if name not in columns)
            raise RunError(f"run {path}: channel {channel}: column {missing} is missing")
    return out


def read_run(path, *, voltage_limit_v: float = 40.0, limits: RunLimits = RUN_LIMITS
             ) -> RunData:
    """Return a run file's channels, checked (see :func:`check_run`).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` or ``.csv`` run file.
    voltage_limit_v : float
        The motors' voltage limit, V (for the saturation check).
    limits : RunLimits
        What the run must satisfy.

    Returns
    -------
    RunData

    Raises
    ------
    RunError
        One line naming the run and the channel.
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        channels = _read_npz(path)
    elif suffix == ".csv":
        channels = _read_csv(path)
    else:
        raise RunError(f"run {path}: give a .npz or .csv run file")
    return check_run(path.name, channels, voltage_limit_v=voltage_limit_v, limits=limits)


def check_run(name: str, channels: dict, *, voltage_limit_v: float = 40.0,
              limits: RunLimits = RUN_LIMITS) -> RunData:
    """Return the channels of a run as :class:`RunData`, or refuse them.

    Refused: a missing channel, a channel of the wrong shape or length, a value that
    is not finite, sample times not increasing uniformly, sampling coarser than
    ``limits.max_period_s``, a run shorter than ``limits.min_duration_s``, a voltage
    beyond the limit, and a stretch longer than ``limits.max_saturated_s`` with a
    motor's voltage at the limit.

    Parameters
    ----------
    name : str
        The run's name for messages.
    channels : dict of str to array_like
        ``time_s``, ``voltage``, ``q_measured``, ``qm_measured``, optionally
        ``current``.
    voltage_limit_v : float
        The motors' voltage limit, V.
    limits : RunLimits
        What the run must satisfy.

    Returns
    -------
    RunData

    Raises
    ------
    RunError
        One line naming the run and the channel.
    """
    arrays = _arrays(name, channels)
    period = _check_sampling(name, arrays["time_s"], limits)
    _check_voltage(name, arrays["voltage"], period, voltage_limit_v, limits)
    return RunData(name=name, time_s=arrays["time_s"], voltage=arrays["voltage"],
                   q_measured=arrays["q_measured"], qm_measured=arrays["qm_measured"],
                   current=arrays.get("current"))


def _refusal(name: str, channel: str, why: str) -> RunError:
    return RunError(f"run {name}: channel {channel}: {why}")


def _arrays(name: str, channels: dict) -> dict[str, np.ndarray]:
    """The channels as float arrays of the right shapes and lengths, all finite."""
    for channel in _REQUIRED:
        if channel not in channels:
            raise _refusal(name, channel, "missing (a run file needs time_s, voltage, "
                                          "q_measured, qm_measured; current is optional)")
    arrays = {}
    for channel in (*_REQUIRED, "current"):
        if channels.get(channel) is None:
            continue
        try:
            array = np.array(channels[channel], dtype=float)
        except (TypeError, ValueError):
            raise _refusal(name, channel, "not numbers") from None
        tail = () if channel == "time_s" else (2,)
        if array.ndim != 1 + len(tail) or array.shape[1:] != tail:
            raise _refusal(name, channel, f"shape {array.shape}; expected "
                                          f"(samples,{' 2' if tail else ''})")
        bad = ~np.isfinite(array)
        if np.any(bad):
            row = int(np.argwhere(bad)[0][0])
            raise _refusal(name, channel, f"value at sample {row} is "
                                          f"{array.reshape(len(array), -1)[row]}: every "
                                          "value must be finite")
        arrays[channel] = array
    samples = arrays["time_s"].shape[0]
    for channel, array in arrays.items():
        if array.shape[0] != samples:
            raise _refusal(name, channel, f"{array.shape[0]} samples but time_s has {samples}")
    return arrays


def _check_sampling(name: str, time_s: np.ndarray, limits: RunLimits) -> float:
    """Refuse non-uniform, coarse or short sampling; return the period, s."""
    if time_s.shape[0] < 3:
        raise _refusal(name, "time_s", f"{time_s.shape[0]} sample(s): a run needs many")
    steps = np.diff(time_s)
    period = float(np.median(steps))
    if not period > 0.0:
        raise _refusal(name, "time_s", "sample times do not increase")
    if float(np.max(np.abs(steps - period))) > limits.uniform_tolerance * period:
        row = int(np.argmax(np.abs(steps - period)))
        raise _refusal(name, "time_s", f"non-uniform sampling: interval {steps[row]:.6g} s "
                                       f"after sample {row} against {period:.6g} s (resample "
                                       "the run uniformly)")
    if period > limits.max_period_s:
        raise _refusal(name, "time_s", f"sampled every {period * 1e3:.4g} ms, coarser than "
                                       f"{limits.max_period_s * 1e3:g} ms")
    duration = float(time_s[-1] - time_s[0])
    if duration < limits.min_duration_s:
        raise _refusal(name, "time_s", f"the run lasts {duration:.4g} s; at least "
                                       f"{limits.min_duration_s:g} s are needed")
    return period


def _check_voltage(name: str, voltage: np.ndarray, period: float, limit_v: float,
                   limits: RunLimits) -> None:
    """Refuse voltages beyond the limit, and long stretches held at it."""
    tolerance = 1e-9 * limit_v
    over = np.abs(voltage) > limit_v + tolerance
    if np.any(over):
        row, joint = (int(v) for v in np.argwhere(over)[0])
        raise _refusal(name, "voltage", f"motor {joint + 1} at sample {row}: "
                                        f"{voltage[row, joint]:g} V beyond the {limit_v:g} V "
                                        "limit")
    at_limit = np.abs(voltage) >= limit_v - tolerance
    for joint in range(2):
        longest = _longest_stretch(at_limit[:, joint]) * period
        if longest > limits.max_saturated_s:
            raise _refusal(name, "voltage", f"motor {joint + 1} is saturated at ±{limit_v:g} V "
                                            f"for {longest:.3g} s at a stretch (at most "
                                            f"{limits.max_saturated_s:g} s)")


def _longest_stretch(flags: np.ndarray) -> int:
    """Return the length of the longest run of True in ``flags``."""
    if not np.any(flags):
        return 0
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[0::2]))
