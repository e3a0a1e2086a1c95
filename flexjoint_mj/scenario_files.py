"""Scenario files: a scenario as JSON, run by every command like a named one.

``--scenario FILE.json`` (simulate, tune, identify) reads a file that
``identify --design`` writes, or that a user writes by hand (docs/file-formats.md,
scenario files). It holds either a closed-loop reference for the controller to follow
(``"reference"``: one path per joint) or an open-loop voltage sequence
(``"voltage"``), which the loop adds to the controller's output where a disturbance
enters, before the plant's limit: under a controller of zero gains the arm is driven
open loop. The paths are those of :mod:`flexjoint_mj.scenarios` plus
:class:`MultisinePath`, a sum of sinusoids faded in from rest.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint_mj.scenarios import (
    ConstantPath,
    JointReference,
    MinimumJerkPath,
    Scenario,
    SinePath,
    SmoothMovePath,
    get_scenario,
)
from flexjoint_mj.signals import as_finite

__all__ = ["MultisinePath", "MultisineVoltage", "SampledVoltage", "FileScenario",
           "read_scenario_file", "write_scenario_file", "scenario_to_dict", "scenario_from_dict",
           "resolve_scenario",
           "FORMAT"]

FORMAT = "flexjoint_mj scenario"
_VERSION = 1


def _fade(t: np.ndarray, fade_s: float, order: int) -> np.ndarray:
    """The fade-in window ``w(t)`` (0 -> 1 over ``fade_s``) and its derivatives."""
    if fade_s <= 0.0:
        out = np.zeros((order + 1,) + t.shape)
        out[0] = 1.0
        return out
    return SmoothMovePath(times_s=(0.0, fade_s), positions_rad=(0.0, 1.0)).derivatives(t, order)


def _tuple(owner: str, name: str, values) -> tuple[float, ...]:
    try:
        items = tuple(values)
    except TypeError:
        raise ValueError(f"{owner}.{name} = {values!r}: give a list of numbers") from None
    return tuple(as_finite(f"{owner}.{name}", v) for v in items)


@dataclasses.dataclass(frozen=True)
class MultisinePath:
    """A joint's angle ``offset + w(t) Σ_k A_k sin(2π f_k t + φ_k)``, faded in from rest.

    ``w`` rises from 0 to 1 over ``fade_s`` along the degree-9 step of
    :class:`~flexjoint_mj.scenarios.SmoothMovePath` (four derivatives zero at both ends),
    so the path starts at ``offset`` at rest and is four times differentiable, as the
    reference feed-forward needs.

    Attributes
    ----------
    offset_rad : float
        Mean angle, rad.
    amplitudes_rad : tuple of float
        Amplitudes, rad.
    frequencies_hz : tuple of float
        Frequencies, Hz (> 0).
    phases_rad : tuple of float
        Phases, rad.
    fade_s : float
        Length of the fade-in, s (>= 0).
    """

    offset_rad: float
    amplitudes_rad: tuple[float, ...]
    frequencies_hz: tuple[float, ...]
    phases_rad: tuple[float, ...]
    fade_s: float = 1.0  # s

    def __post_init__(self) -> None:
        owner = "MultisinePath"
        object.__setattr__(self, "offset_rad", as_finite(f"{owner}.offset_rad", self.offset_rad))
        for name in ("amplitudes_rad", "frequencies_hz", "phases_rad"):
            object.__setattr__(self, name, _tuple(owner, name, getattr(self, name)))
        sizes = {len(self.amplitudes_rad), len(self.frequencies_hz), len(self.phases_rad)}
        if len(sizes) != 1:
            raise ValueError(f"{owner}: give as many amplitudes, frequencies and phases")
        if any(f <= 0.0 for f in self.frequencies_hz):
            raise ValueError(f"{owner}.frequencies_hz: every frequency must be > 0 Hz")
        fade = as_finite(f"{owner}.fade_s", self.fade_s)
        if fade < 0.0:
            raise ValueError(f"{owner}.fade_s = {fade!r}: must be >= 0 s")
        object.__setattr__(self, "fade_s", fade)

    def derivatives(self, t, order: int) -> np.ndarray:
        """Return the angle and its first ``order`` derivatives, ``(order + 1,) + t.shape``.

        Parameters
        ----------
        t : array_like
            Times, s.
        order : int
            Highest derivative.

        Returns
        -------
        ndarray
            Row ``j`` the ``j``-th derivative, rad/s^j (the product rule on ``w · s``).
        """
        t = np.asarray(t, dtype=float)
        sines = np.zeros((order + 1,) + t.shape)
        for amplitude, frequency, phase in zip(self.amplitudes_rad, self.frequencies_hz,
                                               self.phases_rad, strict=True):
            omega = 2.0 * math.pi * frequency
            angle = omega * t + phase
            for j in range(order + 1):
                sines[j] += amplitude * omega**j * np.sin(angle + j * math.pi / 2.0)
        window = _fade(t, self.fade_s, order)
        out = np.zeros_like(sines)
        for j in range(order + 1):
            for k in range(j + 1):
                out[j] += math.comb(j, k) * window[k] * sines[j - k]
        out[0] += self.offset_rad
        return out

    def __call__(self, t):
        """Return ``(q, dq, ddq)`` at the times ``t`` (s), each of ``t``'s shape."""
        q, dq, ddq = self.derivatives(t, 2)
        return q, dq, ddq


@dataclasses.dataclass(frozen=True, eq=False)
class SampledVoltage:
    """Open-loop voltages held over each control period.

    Attributes
    ----------
    period_s : float
        The period each row is held, s.
    values_v : ndarray, shape (rows, 2)
        The voltages, V; the last row holds to the end.
    """

    period_s: float
    values_v: np.ndarray

    def voltage(self, t):
        """Return the voltage at times ``t`` (s), ``t.shape + (2,)``, V."""
        t = np.asarray(t, dtype=float)
        index = np.clip(np.floor(t / self.period_s + 1e-9).astype(int), 0,
                        self.values_v.shape[0] - 1)
        return self.values_v[index]

    def to_dict(self) -> dict[str, Any]:
        """Return the file form."""
        return {"type": "samples", "values_v": self.values_v.tolist()}


@dataclasses.dataclass(frozen=True)
class MultisineVoltage:
    """Open-loop voltages: per motor an offset plus a faded-in multisine, V.

    Attributes
    ----------
    joint1, joint2 : MultisinePath
        Each motor's voltage as such a path (its "rad" read as V).
    """

    joint1: MultisinePath
    joint2: MultisinePath

    def voltage(self, t):
        """Return the voltage at times ``t`` (s), ``t.shape + (2,)``, V."""
        return np.stack([self.joint1.derivatives(t, 0)[0], self.joint2.derivatives(t, 0)[0]],
                        axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """Return the file form."""
        return {"type": "multisine", "joint1": _path_dict(self.joint1)["parameters"],
                "joint2": _path_dict(self.joint2)["parameters"]}


@dataclasses.dataclass(frozen=True, eq=False)
class FileScenario(Scenario):
    """A scenario read from a file: a :class:`Scenario` with what a file may add.

    Attributes
    ----------
    input_voltage : object or None
        Open-loop voltages (``voltage(t) -> (..., 2)``, V) added to the controller's
        output where a disturbance enters; None for a closed-loop reference.
    tuned_for : str or None
        The named scenario whose shipped tunings the file's experiment was made with
        (simulate's shipped controller for it); None: the file's own name.
    meta : dict
        The file's ``meta`` object (what wrote it, the design's figures).

    Notes
    -----
    Equality and hashing are the :class:`Scenario` ones (its fields), so that the
    feed-forward's memo keeps working for a file's scenario.
    """

    input_voltage: Any = dataclasses.field(default=None, kw_only=True)
    tuned_for: str | None = dataclasses.field(default=None, kw_only=True)
    meta: Mapping = dataclasses.field(default_factory=dict, kw_only=True)


_PATHS = {"constant": ConstantPath, "sine": SinePath, "smooth_move": SmoothMovePath,
          "minimum_jerk": MinimumJerkPath, "multisine": MultisinePath}


def _path_dict(path) -> dict[str, Any]:
    for name, cls in _PATHS.items():
        if type(path) is cls:
            values = {f.name: getattr(path, f.name) for f in dataclasses.fields(cls)}
            return {"type": name, "parameters": {k: list(v) if isinstance(v, tuple) else v
                                                 for k, v in values.items()}}
    raise ValueError(f"a {type(path).__name__} path cannot be written to a scenario file; use "
                     f"one of {', '.join(_PATHS)}")


def _path(where: str, data: Any):
    if not isinstance(data, Mapping) or set(data) != {"type", "parameters"}:
        raise ValueError(f"{where}: give {{\"type\": ..., \"parameters\": {{...}}}}")
    cls = _PATHS.get(data["type"])
    if cls is None:
        raise ValueError(f"{where}.type = {data['type']!r}: choose one of {', '.join(_PATHS)}")
    parameters = data["parameters"]
    if not isinstance(parameters, Mapping):
        raise ValueError(f"{where}.parameters: give an object")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(parameters) - known)
    if unknown:
        raise ValueError(f"{where}.parameters: unknown {', '.join(unknown)}; known: "
                         f"{', '.join(sorted(known))}")
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in parameters.items()})
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}: {error}") from None


def _voltage(data: Any, period_s: float):
    if not isinstance(data, Mapping) or "type" not in data:
        raise ValueError("voltage: give {\"type\": \"samples\" | \"multisine\", ...}")
    if data["type"] == "samples":
        values = np.array(data.get("values_v"), dtype=float)
        if values.ndim != 2 or values.shape[1] != 2 or values.shape[0] < 1:
            raise ValueError("voltage.values_v: give rows of two voltages [u1, u2], V")
        if not np.all(np.isfinite(values)):
            raise ValueError("voltage.values_v: every voltage must be finite")
        values.setflags(write=False)
        return SampledVoltage(period_s=period_s, values_v=values)
    if data["type"] == "multisine":
        return MultisineVoltage(*(_path(f"voltage.{joint}", {"type": "multisine",
                                                             "parameters": data.get(joint)})
                                  for joint in ("joint1", "joint2")))
    raise ValueError(f"voltage.type = {data['type']!r}: choose samples or multisine")


_KEYS = {"format", "version", "name", "description", "duration_s", "control_period_s", "q0",
         "start", "reference", "voltage", "tuned_for", "meta"}


def scenario_from_dict(data: Any, *, name: str = "file") -> FileScenario:
    """Return the scenario of a scenario file's JSON object.

    Parameters
    ----------
    data : dict
        The file's object.
    name : str
        The scenario's name when the object has none.

    Returns
    -------
    FileScenario

    Raises
    ------
    ValueError
        Naming what is wrong.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a scenario file holds a JSON object, not a {type(data).__name__}")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_KEYS))}")
    if data.get("format", FORMAT) != FORMAT or data.get("version", _VERSION) != _VERSION:
        raise ValueError(f"format {data.get('format')!r} version {data.get('version')!r}: this "
                         f"version reads {FORMAT!r} version {_VERSION}")
    if ("reference" in data) == ("voltage" in data):
        raise ValueError("give exactly one of reference (closed loop) and voltage (open loop)")
    period = as_finite("control_period_s", data.get("control_period_s", 1e-3))
    q0 = data.get("q0", [0.0, 0.0])
    if "reference" in data:
        reference = data["reference"]
        if not isinstance(reference, Mapping) or set(reference) != {"joint1", "joint2"}:
            raise ValueError("reference: give {\"joint1\": path, \"joint2\": path}")
        paths = [_path(f"reference.{joint}", reference[joint]) for joint in ("joint1", "joint2")]
        input_voltage = None
    else:
        input_voltage = _voltage(data["voltage"], period)
        paths = [ConstantPath(float(v)) for v in q0]
    tuned_for = data.get("tuned_for")
    if tuned_for is not None:
        get_scenario(tuned_for)
    meta = data.get("meta", {})
    if not isinstance(meta, Mapping):
        raise ValueError("meta: give an object")
    return FileScenario(
        name=str(data.get("name", name)), description=str(data.get("description", "")),
        duration_s=data.get("duration_s", 10.0), control_period_s=period, q0=tuple(q0),
        reference=JointReference(*paths), start=data.get("start", "rest"),
        input_voltage=input_voltage, tuned_for=tuned_for, meta=dict(meta))


def scenario_to_dict(scenario: FileScenario) -> dict[str, Any]:
    """Return the JSON object a scenario file holds for ``scenario``.

    Parameters
    ----------
    scenario : FileScenario or Scenario
        A scenario whose reference is a :class:`JointReference` of this module's paths.

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {"format": FORMAT, "version": _VERSION, "name": scenario.name,
                           "description": scenario.description,
                           "duration_s": scenario.duration_s,
                           "control_period_s": scenario.control_period_s,
                           "q0": list(scenario.q0), "start": scenario.start}
    voltage = getattr(scenario, "input_voltage", None)
    if voltage is None:
        out["reference"] = {joint: _path_dict(getattr(scenario.reference, joint))
                            for joint in ("joint1", "joint2")}
    else:
        out["voltage"] = voltage.to_dict()
    if getattr(scenario, "tuned_for", None) is not None:
        out["tuned_for"] = scenario.tuned_for
    if getattr(scenario, "meta", None):
        out["meta"] = dict(scenario.meta)
    return out


def read_scenario_file(path) -> FileScenario:
    """Return the scenario a file describes; its name defaults to the file's stem.

    Raises
    ------
    ValueError
        One line naming the file and what is wrong.
    """
    path = pathlib.Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"scenario file {path}: cannot read it ({error})") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"scenario file {path}: not valid JSON ({error.msg} at line "
                         f"{error.lineno})") from None
    try:
        return scenario_from_dict(data, name=path.stem)
    except ValueError as error:
        raise ValueError(f"scenario file {path}: {error}") from None


def write_scenario_file(scenario: Scenario, path) -> pathlib.Path:
    """Write ``scenario`` as a scenario file (atomically) and return the path.

    Parameters
    ----------
    scenario : Scenario
        The scenario (see :func:`scenario_to_dict`).
    path : str or os.PathLike
        Destination ``.json``.

    Returns
    -------
    pathlib.Path
    """
    from flexjoint_mj.atomic import atomic_write

    path = pathlib.Path(path)
    with atomic_write(path, "w") as handle:
        json.dump(scenario_to_dict(scenario), handle, indent=1)
        handle.write("\n")
    return path


def resolve_scenario(name_or_path: str) -> Scenario:
    """Return a registered scenario by name, or the scenario of a ``.json`` file.

    Raises
    ------
    ValueError
        For an unknown name or a bad file.
    """
    if str(name_or_path).lower().endswith(".json"):
        return read_scenario_file(name_or_path)
    return get_scenario(name_or_path)
