"""Kinds of decentralised joint laws with named scalar parameters, in a few lines.

Most controllers one adds to the package are of one shape: each joint's voltage is
the same law of that joint's errors ``z1 = q_ref - q`` and ``z2 = dq_ref - dq``
(eq. 32-33), with a handful of named numbers per joint (gains, time constants)
that the swarm searches in a box, linearly or on a log scale. For that shape
:func:`joint_law_kind` builds the whole :class:`~flexjoint_mj.kinds.ControllerKind`
from the law and its parameters, and :class:`JointLawController` is the controller
of every such kind: vector, parameter file, per-step use and state.

The law is written once in numpy, batched as :attr:`flexjoint_mj.kinds.TwinLaw.numpy`
takes it, and optionally once more as a compiled numba joint law
(:data:`flexjoint_mj.twin.law.LAW_SIGNATURE`). The per-step controller runs the
numpy law on a batch of one, with its own state zeroed at the start of each run, so
the per-step loop and the twin run the same law with the same state semantics. A
kind without a compiled law runs on the twin's numpy back end (the same numbers,
about a hundred times slower).

Parameter files: ``{"controller": NAME, "joints": [{"kp": .., ...}, {...}]}`` with
exactly the kind's parameter names per joint, and ``"voltage_limit"`` (V) only when
it is not the paper's 40 V.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain
from flexjoint_mj.kinds.base import ControllerKind, TwinLaw
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant
from flexjoint_mj.search_space import Coordinate, ParameterBox

__all__ = ["joint_law_kind", "JointLawController", "DEFAULT_VOLTAGE_LIMIT_V"]

DEFAULT_VOLTAGE_LIMIT_V = PAPER_PLANT.voltage_limit
"""The controllers' saturation unless a file or caller says otherwise, V (section 7)."""

_JOINTS = 2
# The per-sample input these kinds do not have (TwinLaw.kind_input is None: zeros).
_NO_INPUT = np.zeros(_JOINTS)
_NO_INPUT.setflags(write=False)


@dataclasses.dataclass(frozen=True, eq=False)
class _JointLaw:
    """What :func:`joint_law_kind` was given, and the kind's pieces made from it."""

    name: str
    names: tuple[str, ...]
    numpy_law: Callable[..., np.ndarray]
    state_size: int
    check: Callable[[Mapping[str, float]], None] | None
    twin: TwinLaw
    # The kind made from this definition (set once by joint_law_kind, which needs the
    # definition's methods to make it).
    record: Any = None

    @property
    def size(self) -> int:
        return len(self.names)

    def check_joint(self, values: np.ndarray, where: str) -> None:
        """Refuse one joint's finite ``values`` (P,) that the kind's ``check`` refuses."""
        if self.check is None:
            return
        try:
            self.check(dict(zip(self.names, (float(v) for v in values), strict=True)))
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None

    def check_vectors(self, rows: np.ndarray) -> None:
        """The kind's ``check_vectors``: every value finite, every joint past ``check``."""
        blocks = np.asarray(rows, dtype=float).reshape(-1, _JOINTS, self.size)
        bad = ~np.isfinite(blocks)
        if np.any(bad):
            b, joint, i = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(f"controller {b}: joint {joint + 1} {self.names[i]} = "
                             f"{float(blocks[b, joint, i])!r}: must be finite")
        if self.check is not None:
            for b in range(blocks.shape[0]):
                for joint in range(_JOINTS):
                    self.check_joint(blocks[b, joint], f"controller {b}: joint {joint + 1}")

    def from_vector(self, vector: Any, *, voltage_limit: float = DEFAULT_VOLTAGE_LIMIT_V,
                    **options: Any) -> JointLawController:
        """The kind's ``from_vector``; the kind has no options, only the voltage limit."""
        if options:
            raise ValueError(f"controller kind {self.name!r} has no option "
                             f"{', '.join(sorted(options))} (it has none)")
        values = np.asarray(vector, dtype=float).ravel()
        if values.size != _JOINTS * self.size:
            names = ", ".join(f"{n}{j}" for j in (1, 2) for n in self.names)
            raise ValueError(f"a vector of kind {self.name!r} has {_JOINTS * self.size} "
                             f"values [{names}], got {values.size}")
        return JointLawController(self.record, values.reshape(_JOINTS, self.size),
                                  voltage_limit=voltage_limit)

    def from_dict(self, data: Any) -> JointLawController:
        """The kind's ``from_dict``: the file form of the module docstring, checked."""
        if not isinstance(data, Mapping):
            raise ValueError(f"a parameter file of kind {self.name!r} must hold a JSON object")
        if data.get("controller") != self.name:
            raise ValueError(f"controller = {data.get('controller')!r}: expected {self.name!r}")
        unknown = sorted(set(data) - {"controller", "joints", "voltage_limit"})
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(unknown)}: a parameter file of kind "
                             f"{self.name!r} has controller, joints and optionally "
                             "voltage_limit")
        limit = data.get("voltage_limit", DEFAULT_VOLTAGE_LIMIT_V)
        if not (_is_number(limit) and math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"voltage_limit = {limit!r}: must be a finite number > 0 (V)")
        joints = data.get("joints")
        form = "{" + ", ".join(f'"{n}": ..' for n in self.names) + "}"
        if not isinstance(joints, list) or len(joints) != _JOINTS:
            raise ValueError(f"joints must be a list of two objects {form}")
        values = np.empty((_JOINTS, self.size))
        for index, joint in enumerate(joints):
            if not isinstance(joint, Mapping):
                raise ValueError(f"joints[{index}] must be an object {form}")
            missing = [n for n in self.names if n not in joint]
            extra = sorted(set(joint) - set(self.names))
            if missing or extra:
                said = (f"missing {', '.join(missing)}" if missing else
                        f"unknown key(s) {', '.join(extra)}")
                raise ValueError(f"joints[{index}]: {said}; a joint of kind {self.name!r} "
                                 f"has exactly {', '.join(self.names)}")
            for i, name in enumerate(self.names):
                value = joint[name]
                if not (_is_number(value) and math.isfinite(value)):
                    raise ValueError(f"joints[{index}].{name} = {value!r}: must be a finite "
                                     "number")
                values[index, i] = value
            self.check_joint(values[index], f"joints[{index}]")
        return JointLawController(self.record, values, voltage_limit=float(limit))


def _is_number(value: Any) -> bool:
    # JSON true/false decode to bool, which Python counts as a number: not a value here.
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


# The definition behind each kind this module made (by the record's identity), for
# the kind's controllers.
_LAWS: dict[ControllerKind, _JointLaw] = {}


def joint_law_kind(name: str, description: str, parameters: Sequence[Coordinate],
                   numpy_law: Callable[..., np.ndarray], compiled_law: Any = None, *,
                   state_size: int = 0, work_shape: tuple[int, int] = (1, 1),
                   check: Callable[[Mapping[str, float]], None] | None = None
                   ) -> ControllerKind:
    """Return the kind of a decentralised joint law with named scalar parameters.

    Register it with :func:`flexjoint_mj.kinds.register_kind`, or name it in an entry
    point of the group ``flexjoint_mj.controllers`` (a plug-in).

    Parameters
    ----------
    name : str
        The kind's name (lower case; a ``--controller`` choice and the parameter
        files' ``"controller"``).
    description : str
        One line for ``--help`` and reports.
    parameters : sequence of flexjoint_mj.search_space.Coordinate
        One joint's parameters in vector order, each with the range the swarm
        searches it in (log-uniform or linear). Both joints share the ranges; the
        controller vector is joint 1's block then joint 2's.
    numpy_law : callable
        The batched law ``numpy_law(rows, z1, z2, u_kind, limit, period_s, state) -> u``
        of :attr:`flexjoint_mj.kinds.TwinLaw.numpy`: ``rows`` ``(B, 2, P)`` parameter
        blocks, ``z1, z2`` ``(B, 2)`` errors (rad, rad/s), ``u_kind`` ``(2,)`` zeros
        (these kinds have no per-sample input), ``limit`` (V), ``period_s`` (s),
        ``state`` ``(B, 2, state_size)`` updated in place; returns ``(B, 2)`` voltages
        within ``±limit``. The per-step controller runs it too.
    compiled_law : numba dispatcher, optional
        The same law for one joint with :data:`flexjoint_mj.twin.law.LAW_SIGNATURE`
        (``row`` is the joint's ``(P,)`` block, ``state`` its ``(state_size,)``
        values, ``mode`` 0, ``ints`` and ``floats`` ``(1, 1)`` zeros). None: the
        twin runs the kind on its numpy back end (same numbers, slower).
    state_size : int
        Values the law keeps per joint and run (an integrator: 1), zero at the start
        of every run.
    work_shape : (int, int)
        Shape of the compiled law's scratch array.
    check : callable, optional
        ``check(values)`` with one joint's finite values by name
        (``{"kp": 20.0, ...}``): raises ``ValueError`` naming a value the law does not
        accept and what it must be (``"ki = -1.0: must be >= 0"``). Every controller
        of the kind passes it (vectors, files, batches); None accepts any finite
        values.

    Returns
    -------
    ControllerKind
        With no options; its controllers are :class:`JointLawController`.

    Raises
    ------
    ValueError
        For an invalid name, parameter list, law or size; the message says which.
    """
    box = ParameterBox(name, tuple(parameters))
    names = tuple(c.name for c in box.coordinates)
    if check is not None and not callable(check):
        raise ValueError(f"kind {name!r}: check must be callable (or None), "
                         f"not a {type(check).__name__}")
    twin = TwinLaw(numpy=numpy_law, compiled=compiled_law, state_size=state_size,
                   work_shape=work_shape)
    law = _JointLaw(name=name, names=names, numpy_law=numpy_law,
                    state_size=twin.state_size, check=check, twin=twin)

    def twin_law() -> TwinLaw:
        return twin

    kind = ControllerKind(
        name=name, description=description, per_joint_names=names,
        from_vector=law.from_vector, from_dict=law.from_dict,
        search_space=box.with_ranges, twin_law=twin_law, check_vectors=law.check_vectors,
    )
    object.__setattr__(law, "record", kind)
    _LAWS[kind] = law
    return kind


def _law_of(kind: Any) -> _JointLaw:
    if isinstance(kind, str):
        from flexjoint_mj.kinds.registry import get_kind

        kind = get_kind(kind)
    law = _LAWS.get(kind) if isinstance(kind, ControllerKind) else None
    if law is None:
        raise ValueError(f"kind = {getattr(kind, 'name', kind)!r} was not made by "
                         "joint_law_kind(): a JointLawController holds those kinds only")
    return law


@dataclasses.dataclass(frozen=True, eq=False)
class JointLawController:
    """A controller of a kind made by :func:`joint_law_kind`: its values and limit.

    Parameters
    ----------
    kind : ControllerKind or str
        The kind (as :func:`joint_law_kind` returned it) or the name of a registered
        one; the attribute is then the kind's name, as every controller's is.
    values : array_like, shape (2, P)
        Joint 1's and joint 2's parameters in the kind's order; stored as a read-only
        copy.
    voltage_limit : float
        The controller's own saturation, V (default the paper's 40 V).
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        Reference feed-forward added to its voltage wherever it runs
        (:mod:`flexjoint_mj.feedforward`); the parameter file carries it.
    integral_gain : (float, float)
        Integral gains of joint 1 and joint 2, V/(rad·s), applied by every closed loop
        after this law (:mod:`flexjoint_mj.integral`); default none, ``(0, 0)``; the
        parameter file carries it.
    model : PlantParams
        The plant the controller believes in: the constants of its feed-forward, planned
        start and observer wherever it runs (:func:`flexjoint_mj.kinds.files.controller_model`);
        default the paper's; the parameter file carries it.
    observer : ObserverSettings or None
        Observer-based feedback (:mod:`flexjoint_mj.observer`): the law acts on the
        observed error from the planned state and the estimated disturbances are
        cancelled; default None, none (the parameter file's ``"observer"``).

    Raises
    ------
    ValueError
        For a kind not made by :func:`joint_law_kind`, a wrong shape, a value that is
        not finite or that the kind's ``check`` refuses, or a limit that is not > 0.
    """

    kind: Any
    values: Any
    voltage_limit: float = DEFAULT_VOLTAGE_LIMIT_V
    feedforward: str = "none"
    integral_gain: tuple[float, float] = NO_INTEGRAL
    model: PlantParams = PAPER_PLANT
    observer: Any = None
    _law: Any = dataclasses.field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        law = _law_of(self.kind)
        try:
            values = np.array(self.values, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"values = {self.values!r}: give (2, {law.size}) numbers, the "
                             f"{', '.join(law.names)} of each joint") from None
        if values.shape != (_JOINTS, law.size):
            raise ValueError(f"values have shape {values.shape}: a controller of kind "
                             f"{law.name!r} has (2, {law.size}), the {', '.join(law.names)} "
                             "of each joint")
        for joint in range(_JOINTS):
            for i, name in enumerate(law.names):
                if not math.isfinite(values[joint, i]):
                    raise ValueError(f"joint {joint + 1} {name} = {float(values[joint, i])!r}: "
                                     "must be finite")
            law.check_joint(values[joint], f"joint {joint + 1}")
        limit = float(self.voltage_limit) if _is_number(self.voltage_limit) else math.nan
        if not (math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"voltage_limit = {self.voltage_limit!r}: must be finite and > 0 V")
        values.setflags(write=False)
        object.__setattr__(self, "kind", law.name)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "voltage_limit", limit)
        object.__setattr__(self, "feedforward", check_feedforward(self.feedforward))
        object.__setattr__(self, "integral_gain", check_integral_gain(self.integral_gain))
        check_plant(self.model)
        object.__setattr__(self, "_law", law)

    def __eq__(self, other: Any) -> bool:
        if not isinstance(other, JointLawController):
            return NotImplemented
        return (self.kind == other.kind and self.voltage_limit == other.voltage_limit
                and self.feedforward == other.feedforward
                and self.integral_gain == other.integral_gain and self.model == other.model
                and self.observer == other.observer
                and np.array_equal(self.values, other.values))

    __hash__ = None  # type: ignore[assignment]  # equal controllers hold equal arrays, which do not hash

    def __reduce__(self):
        # By the kind's name: a pickled controller is rebuilt from the registry.
        return (JointLawController, (self.kind, self.values, self.voltage_limit,
                                     self.feedforward, self.integral_gain, self.model,
                                     self.observer))

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """One joint's parameter names, in vector order."""
        return self._law.names

    def options(self) -> dict[str, Any]:
        """Return the kind's options this controller carries (none: ``{}``)."""
        return {}

    def to_vector(self) -> np.ndarray:
        """Return the contract vector: joint 1's parameters, then joint 2's."""
        return self.values.ravel().copy()

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form ``{"controller": kind, "joints": [...]}``."""
        data: dict[str, Any] = {
            "controller": self.kind,
            "joints": [{name: float(v) for name, v in zip(self._law.names, joint, strict=True)}
                       for joint in self.values],
        }
        if self.voltage_limit != DEFAULT_VOLTAGE_LIMIT_V:
            data["voltage_limit"] = self.voltage_limit
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> JointLawController:
        """Build from a parameter file of a registered kind made by :func:`joint_law_kind`.

        Raises
        ------
        ValueError
            Naming the JSON location of what is wrong.
        """
        if not isinstance(data, Mapping) or not isinstance(data.get("controller"), str):
            raise ValueError('a parameter file must hold a JSON object {"controller": NAME, '
                             '"joints": [...]}')
        return _law_of(data["controller"]).from_dict(data)

    def _voltages(self, z1: np.ndarray, z2: np.ndarray, state: np.ndarray, period_s: float,
                  rows: np.ndarray) -> np.ndarray:
        return self._law.numpy_law(rows, z1, z2, _NO_INPUT, self.voltage_limit, period_s,
                                   state)

    def __call__(self, q_ref, dq_ref, q, dq, *,
                 period_s: float = 1e-3) -> np.ndarray:
        """Return the voltages ``(..., 2)``, V, of the law with its state at zero.

        That is the whole law for a stateless kind, and the first step of a run for a
        stateful one: the closed loop runs :meth:`stepper` instead, which keeps the
        state from step to step.

        Parameters
        ----------
        q_ref, dq_ref : array_like, shape (..., 2)
            Reference angles (rad) and rates (rad/s).
        q, dq : array_like, shape (..., 2)
            Measured link angles (rad) and rates (rad/s).
        period_s : float
            Control period the law is told, s (default 1 ms).
        """
        shape = np.broadcast_shapes(np.shape(q_ref), np.shape(dq_ref), np.shape(q),
                                    np.shape(dq))
        if not shape or shape[-1] != _JOINTS:
            raise ValueError(f"inputs have shape {shape}: the last axis must be the 2 joints")
        q_ref, dq_ref, q, dq = (np.broadcast_to(np.asarray(a, dtype=float), shape)
                                .reshape(-1, _JOINTS) for a in (q_ref, dq_ref, q, dq))
        count = q_ref.shape[0]
        rows = np.ascontiguousarray(np.broadcast_to(self.values, (count,) + self.values.shape))
        state = np.zeros((count, _JOINTS, self._law.state_size))
        # eq. (32)-(33): the errors the law sees
        return self._voltages(q_ref - q, dq_ref - dq, state, period_s, rows).reshape(shape)

    def stepper(self, control_period_s: float) -> Callable[..., np.ndarray]:
        """Return a fresh per-run controller ``step(q_ref, dq_ref, q, dq) -> u`` (2,), V.

        Each call is one control period: the numpy law on a batch of one, with this
        run's state (zero at the start, as the twin's), so a stateful law (an
        integrator, a filter) behaves in the per-step loop as on the twin.
        :func:`flexjoint_mj.closed_loop.run` asks for one at the start of every run.

        Parameters
        ----------
        control_period_s : float
            The period between calls, s.
        """
        period = float(control_period_s)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"control_period_s = {control_period_s!r}: must be finite "
                             "and > 0 s")
        rows = np.ascontiguousarray(self.values[None])
        state = np.zeros((1, _JOINTS, self._law.state_size))

        def step(q_ref, dq_ref, q, dq) -> np.ndarray:
            z1 = (np.asarray(q_ref, dtype=float) - q).reshape(1, _JOINTS)
            z2 = (np.asarray(dq_ref, dtype=float) - dq).reshape(1, _JOINTS)
            return self._voltages(z1, z2, state, period, rows)[0]

        return step
