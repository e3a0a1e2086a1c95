"""The record of one closed-loop run, and its files.

A :class:`Trajectory` holds every signal of a run sampled at the control rate,
``t_k = k * control_period`` for ``k = 0 .. N``, with all arrays aligned on the
same ``N + 1`` rows. It saves itself to ``.npz`` (exact, loadable) or ``.csv``
(for spreadsheets and users' own scripts); both writes are atomic, so an
interrupted save never leaves a half-written file behind.
"""

from __future__ import annotations

import dataclasses
import io
import json
import pathlib
import zipfile
from typing import Any

import numpy as np

from flexjoint_mj.atomic import atomic_write

__all__ = ["Trajectory", "atomic_write", "load", "STATE_COLUMNS"]

# Column names of the state, in the package's state order (docs/model.md).
STATE_COLUMNS = ("q1", "q2", "qm1", "qm2", "dq1", "dq2", "dqm1", "dqm2", "i1", "i2")

_FORMAT_VERSION = 1
_ARRAY_FIELDS = ("time_s", "q_ref", "dq_ref", "state", "measured", "voltage",
                 "controller_voltage")


def _frozen_array(name: str, value, shape_tail: tuple[int, ...], rows: int | None) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
        expected = ("N+1",) + shape_tail
        raise ValueError(
            f"Trajectory.{name} has shape {array.shape}; expected {expected}"
        )
    if rows is not None and array.shape[0] != rows:
        raise ValueError(
            f"Trajectory.{name} has {array.shape[0]} rows but time_s has {rows}; "
            "all arrays must share the N + 1 sample rows"
        )
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """Signals of one closed-loop run, sampled at ``t_k = k * Tc``, ``k = 0 .. N``.

    Every array has ``N + 1`` rows aligned on ``time_s``; the arrays are copied
    and made read-only on construction.

    Attributes
    ----------
    time_s : ndarray, shape (N + 1,)
        Sample times, s.
    q_ref, dq_ref : ndarray, shape (N + 1, 2)
        Reference angles (rad) and velocities (rad/s).
    state : ndarray, shape (N + 1, 10)
        Plant state at each sample, order
        ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]``.
    measured : ndarray, shape (N + 1, 4)
        ``(q1, q2, dq1, dq2)`` as the controller saw them at each sample (after the
        transport delay), rad and rad/s.
    voltage : ndarray, shape (N + 1, 2)
        Voltage applied to the plant over period ``k`` (controller voltage plus
        disturbance, limited to ±voltage_limit), V. The last row repeats the one
        before, so that every array has the same rows.
    controller_voltage : ndarray, shape (N + 1, 2)
        The controller's own voltage over period ``k``, before the disturbance, V;
        last row repeated likewise.
    fuzzy_inputs : ndarray, shape (N + 1, 2, 2), or None
        Scaled fuzzy inputs ``[joint, (x1, x2)]`` when the controller provides
        ``scaled_inputs``, else None.
    scenario : str
        Name of the scenario that was run.
    meta : dict
        JSON-ready details of the run (settings, plant and controller names, why it
        stopped early).
    diverged : bool
        True when the run stopped early on a non-finite or diverging state or a
        non-finite controller voltage; the rows after the last good sample are NaN.
    sensed : ndarray, shape (N + 1, 6), or None
        What the sensors read at each sample, before the transport delay
        ``[q1, q2, qm1, qm2, dq1, dq2]`` (rad, rad/s; :mod:`flexjoint_mj.sensors`);
        None with ideal sensors (the controller then saw the true state).
    """

    time_s: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    voltage: np.ndarray
    controller_voltage: np.ndarray
    fuzzy_inputs: np.ndarray | None
    scenario: str
    meta: dict = dataclasses.field(default_factory=dict)
    diverged: bool = False
    sensed: np.ndarray | None = None

    def __post_init__(self) -> None:
        time_s = _frozen_array("time_s", self.time_s, (), None)
        rows = time_s.shape[0]
        if rows < 2:
            raise ValueError(f"Trajectory.time_s has {rows} sample(s); a run has at least two")
        set_ = object.__setattr__
        set_(self, "time_s", time_s)
        set_(self, "q_ref", _frozen_array("q_ref", self.q_ref, (2,), rows))
        set_(self, "dq_ref", _frozen_array("dq_ref", self.dq_ref, (2,), rows))
        set_(self, "state", _frozen_array("state", self.state, (10,), rows))
        set_(self, "measured", _frozen_array("measured", self.measured, (4,), rows))
        set_(self, "voltage", _frozen_array("voltage", self.voltage, (2,), rows))
        set_(self, "controller_voltage",
             _frozen_array("controller_voltage", self.controller_voltage, (2,), rows))
        if self.fuzzy_inputs is not None:
            set_(self, "fuzzy_inputs",
                 _frozen_array("fuzzy_inputs", self.fuzzy_inputs, (2, 2), rows))
        if self.sensed is not None:
            set_(self, "sensed", _frozen_array("sensed", self.sensed, (6,), rows))
        if not isinstance(self.scenario, str):
            raise ValueError(f"Trajectory.scenario = {self.scenario!r}: give the scenario's name")
        set_(self, "meta", dict(self.meta))
        set_(self, "diverged", bool(self.diverged))

    @property
    def q(self) -> np.ndarray:
        """Return the link angles, rad, shape (N + 1, 2)."""
        return self.state[:, 0:2]

    @property
    def dq(self) -> np.ndarray:
        """Return the link velocities, rad/s, shape (N + 1, 2)."""
        return self.state[:, 4:6]

    @property
    def error(self) -> np.ndarray:
        """Return the tracking error ``q_ref - q``, rad, shape (N + 1, 2)."""
        return self.q_ref - self.q

    @property
    def error_rate(self) -> np.ndarray:
        """Return the velocity error ``dq_ref - dq``, rad/s, shape (N + 1, 2)."""
        return self.dq_ref - self.dq

    @property
    def n_steps(self) -> int:
        """Return the number of control periods ``N``."""
        return self.time_s.shape[0] - 1

    def run_channels(self) -> dict[str, np.ndarray]:
        """Return the run-file channels: what an identification of the arm reads.

        Returns
        -------
        dict of str to ndarray
            ``q_measured`` and ``qm_measured``, ``(N + 1, 2)``: the link and rotor
            angles as the sensors gave them, before any delay (the true angles with
            ideal sensors), rad; ``current``, ``(N + 1, 2)``: the armature currents,
            A (the plant's, as an ideal current sensor reads them).
        """
        read = self.state[:, 0:4] if self.sensed is None else self.sensed[:, 0:4]
        return {"q_measured": read[:, 0:2], "qm_measured": read[:, 2:4],
                "current": self.state[:, 8:10]}

    def _arrays(self) -> dict[str, np.ndarray]:
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        # Derived, so not read back by load(): the run-file channels.
        arrays.update(self.run_channels())
        if self.fuzzy_inputs is not None:
            arrays["fuzzy_inputs"] = self.fuzzy_inputs
        if self.sensed is not None:
            arrays["sensed"] = self.sensed
        return arrays

    def _header(self) -> dict[str, Any]:
        return {
            "format_version": _FORMAT_VERSION,
            "scenario": self.scenario,
            "diverged": self.diverged,
            "meta": self.meta,
        }

    def save(self, path) -> pathlib.Path:
        """Write the trajectory to ``path``, choosing the format by suffix, and return the path.

        ``.npz`` keeps every array exactly and is read back by :func:`load`.
        ``.csv`` writes one row per sample with a header row of column names
        (``time_s``, ``q_ref1`` ..., the state names, ``measured_q1`` ...,
        ``voltage1`` ..., ``controller_voltage1`` ..., the fuzzy inputs
        ``x1_joint1, x2_joint1, x1_joint2, x2_joint2`` and the sensed values when
        present, then the run-file channels ``q_measured1, q_measured2, qm_measured1,
        qm_measured2, current1, current2``, :meth:`run_channels`), preceded by
        one comment line ``# {json}`` holding the scenario, the divergence flag and
        ``meta``. Both writes are atomic.

        Parameters
        ----------
        path : str or os.PathLike
            Destination ending in ``.npz`` or ``.csv``.

        Returns
        -------
        pathlib.Path
            The path written.

        Raises
        ------
        ValueError
            If the suffix is neither ``.npz`` nor ``.csv``.
        """
        path = pathlib.Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            with atomic_write(path, "wb") as handle:
                # Any: numpy's stubs (some versions) cannot tell these names from savez's
                # own keywords.
                arrays: dict[str, Any] = {"header": np.array(json.dumps(self._header())),
                                          **self._arrays()}
                np.savez(handle, **arrays)
        elif suffix == ".csv":
            names, columns = self._csv_columns()
            buffer = io.StringIO()
            buffer.write("# " + json.dumps(self._header()) + "\n")
            np.savetxt(buffer, columns, delimiter=",", header=",".join(names),
                       comments="", fmt="%.17g")
            with atomic_write(path, "w") as handle:
                handle.write(buffer.getvalue())
        else:
            raise ValueError(
                f"cannot save a trajectory as {str(path)!r}: use a .npz or .csv file name"
            )
        return path

    def _csv_columns(self) -> tuple[list[str], np.ndarray]:
        names = ["time_s", "q_ref1", "q_ref2", "dq_ref1", "dq_ref2", *STATE_COLUMNS,
                 "measured_q1", "measured_q2", "measured_dq1", "measured_dq2",
                 "voltage1", "voltage2", "controller_voltage1", "controller_voltage2"]
        parts = [self.time_s[:, None], self.q_ref, self.dq_ref, self.state, self.measured,
                 self.voltage, self.controller_voltage]
        if self.fuzzy_inputs is not None:
            names += ["x1_joint1", "x2_joint1", "x1_joint2", "x2_joint2"]
            parts.append(self.fuzzy_inputs.reshape(-1, 4))
        if self.sensed is not None:
            names += ["sensed_q1", "sensed_q2", "sensed_qm1", "sensed_qm2", "sensed_dq1",
                      "sensed_dq2"]
            parts.append(self.sensed)
        channels = self.run_channels()
        names += ["q_measured1", "q_measured2", "qm_measured1", "qm_measured2", "current1",
                  "current2"]
        parts += [channels["q_measured"], channels["qm_measured"], channels["current"]]
        return names, np.hstack(parts)

    @classmethod
    def load(cls, path) -> Trajectory:
        """Return the trajectory saved by :meth:`Trajectory.save` in a ``.npz`` file.

        Parameters
        ----------
        path : str or os.PathLike
            A ``.npz`` file written by :meth:`Trajectory.save`.

        Returns
        -------
        Trajectory
            The trajectory, equal array for array to the one saved.

        Raises
        ------
        ValueError
            If the file is not ``.npz``, cannot be read, or is not a trajectory file.
        """
        path = pathlib.Path(path)
        if path.suffix.lower() != ".npz":
            raise ValueError(
                f"cannot load {str(path)!r}: trajectories load from .npz "
                "(CSV is for reading elsewhere)"
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                contents = {name: data[name] for name in data.files}
        except (OSError, ValueError, zipfile.BadZipFile) as error:
            raise ValueError(f"cannot read trajectory file {str(path)!r}: {error}") from None
        missing = [name for name in ("header", *_ARRAY_FIELDS) if name not in contents]
        if missing:
            raise ValueError(
                f"{str(path)!r} is not a trajectory file: missing {', '.join(missing)}"
            )
        try:
            header = json.loads(str(contents.pop("header")))
        except ValueError:
            raise ValueError(f"{str(path)!r} is not a trajectory file: unreadable header") from None
        if not isinstance(header, dict) or header.get("format_version") != _FORMAT_VERSION:
            raise ValueError(
                f"{str(path)!r} has trajectory format "
                f"{header.get('format_version') if isinstance(header, dict) else None!r}; "
                f"this version reads format {_FORMAT_VERSION}"
            )
        return cls(
            fuzzy_inputs=contents.pop("fuzzy_inputs", None),
            sensed=contents.pop("sensed", None),
            scenario=header["scenario"],
            meta=header["meta"],
            diverged=header["diverged"],
            **{name: contents[name] for name in _ARRAY_FIELDS},
        )


load = Trajectory.load
