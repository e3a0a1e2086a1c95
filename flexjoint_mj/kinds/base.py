"""The record of a controller kind: everything the package needs to know about one.

A *kind* (``"t1"``, ``"it2"``, ``"pd"``, or a plug-in's) is a frozen
:class:`ControllerKind`: its name and description, how a flat parameter vector
maps to a controller and back, how its parameter files read and write, the box a
swarm searches, its non-tuned settings (*options*, such as the IT2 type reducer),
and how the batched twin evaluates it (:class:`TwinLaw`). The rest of the package
asks the registry (:mod:`flexjoint_mj.kinds.registry`) for the record and never
compares kind names.

A controller object of any kind offers (see :class:`flexjoint_mj.protocols.Controller`):
``kind`` (the record's name), ``voltage_limit`` (V), ``__call__(q_ref, dq_ref, q, dq)
-> u`` (V), ``to_vector()``, ``to_dict()`` (the parameter-file form) and ``options()``
(its option values, as the kind's ``from_vector`` takes them); its class is a dataclass
with the fields ``feedforward``, ``integral_gain`` and ``model`` (the plant it believes
in), which the parameter-file layer reads and writes for every kind
(:mod:`flexjoint_mj.kinds.files`); a controller whose law
keeps state also offers ``stepper(control_period_s)``, a fresh per-run callable the
per-step loop uses instead (see :mod:`flexjoint_mj.kinds.generic`, which gives all of
this to kinds of per-joint laws).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["ControllerKind", "TwinLaw", "NAME_PATTERN"]

NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_.+-]*$")
"""Kind names: lower case, starting with a letter (they are command-line choices)."""


def _constant(name: str, value: Any, dtype) -> np.ndarray:
    array = np.ascontiguousarray(np.asarray(value, dtype=dtype))
    if array.ndim != 2:
        raise ValueError(f"TwinLaw.{name} must be a 2-D array, got shape {array.shape}")
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class TwinLaw:
    """How the batched twin evaluates a batch of controllers of one kind.

    Attributes
    ----------
    numpy : callable
        The readable, batched law: ``numpy(rows, z1, z2, u_kind, limit, period_s,
        state) -> u`` with ``rows`` ``(B, 2, P)`` (each run's two joint blocks),
        ``z1, z2`` ``(B, 2)`` (rad, rad/s), ``u_kind`` ``(2,)`` (V, this sample's
        :attr:`kind_input` row), ``limit`` (V), ``period_s`` (s) and ``state``
        ``(B, 2, state_size)`` (updated in place), returning ``(B, 2)`` voltages
        within ``±limit``. The twin's numpy back end runs it; it is what the
        compiled law is tested against, and the fallback for kinds without one.
    compiled : numba dispatcher or None
        The same law per joint with :data:`flexjoint_mj.twin.law.LAW_SIGNATURE`;
        None runs the kind on the numpy back end only (correct, slower).
    mode : int
        Passed to the compiled law as ``mode``.
    ints, floats : ndarray
        2-D constants passed to the compiled law (int64 and float64).
    work_shape : tuple of int
        Shape of the per-run scratch of the compiled law.
    state_size : int
        Persistent values per joint and run (zero at the start of every run).
    kind_input : callable or None
        ``kind_input(q_ref, dq_ref) -> (N + 1, 2)`` V: a per-sample input of the
        kind computed from the reference before the loop (the PD's gravity voltage);
        None for none (zeros).
    """

    numpy: Callable[..., np.ndarray]
    compiled: Any = None
    mode: int = 0
    ints: Any = dataclasses.field(default_factory=lambda: np.zeros((1, 1), dtype=np.int64))
    floats: Any = dataclasses.field(default_factory=lambda: np.zeros((1, 1)))
    work_shape: tuple[int, int] = (1, 1)
    state_size: int = 0
    kind_input: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        if not callable(self.numpy):
            raise ValueError("TwinLaw.numpy must be the batched numpy law (a callable)")
        object.__setattr__(self, "ints", _constant("ints", self.ints, np.int64))
        object.__setattr__(self, "floats", _constant("floats", self.floats, np.float64))
        shape = tuple(int(v) for v in self.work_shape)
        if len(shape) != 2 or min(shape) < 1:
            raise ValueError(f"TwinLaw.work_shape = {self.work_shape!r}: two sizes >= 1")
        object.__setattr__(self, "work_shape", shape)
        if int(self.state_size) < 0:
            raise ValueError(f"TwinLaw.state_size = {self.state_size!r}: must be >= 0")
        object.__setattr__(self, "state_size", int(self.state_size))
        object.__setattr__(self, "mode", int(self.mode))

    def joint_inputs(self, q_ref: np.ndarray, dq_ref: np.ndarray) -> np.ndarray:
        """Return :attr:`kind_input` of a reference, ``(N + 1, 2)`` V (zeros without one)."""
        if self.kind_input is None:
            return np.zeros(np.shape(q_ref))
        values = np.asarray(self.kind_input(q_ref, dq_ref), dtype=float)
        if values.shape != np.shape(q_ref) or not np.all(np.isfinite(values)):
            raise ValueError(
                f"the kind's input has shape {values.shape} for a reference of shape "
                f"{np.shape(q_ref)}, or is not finite"
            )
        return values


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerKind:
    """One kind of controller, as the package and its commands know it.

    Attributes
    ----------
    name : str
        The kind's name: the ``"controller"`` of its parameter files and the
        ``--controller`` choice (lower case, see :data:`NAME_PATTERN`).
    description : str
        One line for ``--help`` and reports.
    per_joint_names : tuple of str
        Names of one joint's parameters in vector order; a controller's vector is
        joint 1's block then joint 2's (``2 * len(per_joint_names)`` values).
    from_vector : callable
        ``from_vector(vector, **options) -> controller``; raises ``ValueError``
        naming the bad entry.
    from_dict : callable
        ``from_dict(data) -> controller`` from the decoded parameter file (without
        its ``"meta"``); raises ``ValueError`` naming the JSON location.
    search_space : callable
        ``search_space(**ranges)``: the box the swarm searches, an object with
        ``kind``, ``dims``, ``lower``, ``upper``, ``names``, ``decode(z)``,
        ``encode(v)``, ``contains(v)`` and ``ranges()`` (see
        :mod:`flexjoint_mj.search_space`).
    twin_law : callable
        ``twin_law(**options) -> TwinLaw`` for a batch with these option values.
    check_vectors : callable
        ``check_vectors(rows)`` for rows ``(B, dims)`` of finite values: raises
        ``ValueError`` naming the controller (row) and the value that is invalid.
    options : mapping
        The kind's options and their defaults (e.g. ``{"type_reduction": "km"}``):
        settings a controller carries that the swarm does not tune. An option named
        ``model`` is the controller's model (a :class:`~flexjoint_mj.params.PlantParams`,
        the one every controller carries): a kind whose law uses the plant's constants
        (the PD's gravity compensation) declares it and gets the controller's model in
        it; no other kind needs it for the loops' feed-forward.
    check_options : callable or None
        ``check_options(**options) -> dict``: validated option values (``ValueError``
        otherwise); None accepts the defaults' keys as they are.
    describe : callable or None
        ``describe(controller) -> dict`` of named, JSON-ready values for reports
        (scaling factors, gains); None: the vector by :attr:`per_joint_names`.
    plot_parameters : callable or None
        ``plot_parameters(controller, path)`` writes a PNG of what the parameters
        mean (the fuzzy kinds' membership functions); None: no such figure.
    swarm_options : callable or None
        ``swarm_options(**options) -> dict``: options the swarm's twin may evaluate in
        place of these because they give the same numbers faster (IT2: every interval
        reducer as the exact enumeration); None: the options as they are.
    observer_feedback : callable or None
        ``observer_feedback(rows, model, period_s, observer) -> (B, 2, 16)``: the
        observer-based state feedback of each vector (``rows`` ``(B, dims)``), the
        :class:`flexjoint_mj.observer.FeedbackGains` ``[state, integral]`` per joint,
        for a kind whose feedback is the observer's (the LQR kind's): its controllers
        always run with an observer. None: the kind's own law acts on the observed error
        when a controller asks for an observer.
    """

    name: str
    description: str
    per_joint_names: tuple[str, ...]
    from_vector: Callable[..., Any]
    from_dict: Callable[[Mapping[str, Any]], Any]
    search_space: Callable[..., Any]
    twin_law: Callable[..., TwinLaw]
    check_vectors: Callable[[np.ndarray], None]
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    check_options: Callable[..., dict] | None = None
    describe: Callable[[Any], dict] | None = None
    plot_parameters: Callable[[Any, Any], None] | None = None
    swarm_options: Callable[..., dict] | None = None
    observer_feedback: Callable[..., np.ndarray] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            raise ValueError(
                f"controller kind name {self.name!r}: use lower-case letters, digits and "
                "'_.+-', starting with a letter"
            )
        names = tuple(str(n) for n in self.per_joint_names)
        if not names or len(set(names)) != len(names):
            raise ValueError(f"kind {self.name!r}: per_joint_names must be distinct and "
                             "not empty")
        object.__setattr__(self, "per_joint_names", names)
        for field in ("from_vector", "from_dict", "search_space", "twin_law",
                      "check_vectors"):
            if not callable(getattr(self, field)):
                raise ValueError(f"kind {self.name!r}: {field} must be callable")
        object.__setattr__(self, "options", dict(self.options))

    @property
    def dims(self) -> int:
        """Length of a controller vector (both joints)."""
        return 2 * len(self.per_joint_names)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the whole vector's entries, ``"j1.kp"``, ..., ``"j2.kd"``."""
        return tuple(f"j{joint}.{name}" for joint in (1, 2) for name in self.per_joint_names)

    def option_values(self, **options: Any) -> dict[str, Any]:
        """Return the full, validated option values: defaults updated with ``options``.

        Raises
        ------
        ValueError
            For an option the kind does not have, or a value it refuses.
        """
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            known = ", ".join(self.options) or "none"
            raise ValueError(f"controller kind {self.name!r} has no option "
                             f"{', '.join(unknown)} (its options: {known})")
        values = {**self.options, **options}
        if self.check_options is not None:
            values = dict(self.check_options(**values))
        return values

    def fast_options(self, **options: Any) -> dict[str, Any]:
        """Return the options a swarm evaluates in place of ``options`` (same numbers)."""
        values = self.option_values(**options)
        if self.swarm_options is None:
            return values
        return self.option_values(**self.swarm_options(**values))
