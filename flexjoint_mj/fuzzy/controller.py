"""Joint and two-joint fuzzy controllers: scaling factors around a fuzzy system.

Per joint (section 6): errors ``z1 = q_ref - q`` (rad) and ``z2 = dq_ref - dq``
(rad/s) (eq. 32-33), scaled inputs ``x = clip([k1*z1, k2*z2], -1, 1)`` (eq. 31, as
written; the clip is the normalised universe, docs/paper-corrections.md), fuzzy output ``y(x)`` and
voltage ``u = k0*y`` (eq. 23) saturated to the motor limit. The two joints have
their own systems and scaling factors (Table 3's ``k`` and ``k'``) and are
evaluated together: stacked parameters, one numpy call for a batch, one compiled
kernel call for a single step.

These are definitions (frozen); a closed loop that runs them lives elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.fuzzy.inference import it2_output, t1_output
from flexjoint_mj.fuzzy.membership import check_vector, show, vector_size
from flexjoint_mj.fuzzy.rules import PAPER_RULES, RuleBase
from flexjoint_mj.fuzzy.systems import IT2FLC, T1FLC
from flexjoint_mj.fuzzy.type_reduction import TYPE_REDUCERS, check_type_reduction
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant

__all__ = ["JointController", "FuzzyController", "SCALING_NAMES", "FLC_CLASSES"]

SCALING_NAMES = ("k1", "k2", "k0")
FLC_CLASSES = {"t1": T1FLC, "it2": IT2FLC}
_JOINTS = 2


def _scaling(value: Any, where: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} = {show(value)}: a scaling factor must be a number")
    number = float(value)
    if not math.isfinite(number) or not number > 0.0:
        raise ValueError(f"{where} = {show(value)}: a scaling factor must be finite and > 0")
    return number


def _voltage_limit(value: Any, where: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} = {show(value)}: the voltage limit must be a number (V)")
    number = float(value)
    if math.isnan(number) or not number > 0.0:
        raise ValueError(
            f"{where} = {show(value)}: the voltage limit must be > 0 V (inf for no saturation)"
        )
    return number


def _kind(kind: Any) -> str:
    if kind not in FLC_CLASSES:
        raise ValueError(
            f"controller kind = {kind!r}: unknown; use one of "
            f"{', '.join(repr(name) for name in FLC_CLASSES)}"
        )
    return kind


@dataclasses.dataclass(frozen=True)
class JointController:
    """One joint's fuzzy controller: a fuzzy system between scaling factors.

    Parameters
    ----------
    flc : T1FLC or IT2FLC
        The normalised fuzzy system.
    k1 : float
        Input scaling of the position error, 1/rad (eq. 31), > 0.
    k2 : float
        Input scaling of the velocity error, s/rad (eq. 31), > 0.
    k0 : float
        Output scaling, V (eq. 23), > 0.
    """

    flc: T1FLC | IT2FLC
    k1: float
    k2: float
    k0: float

    def __post_init__(self) -> None:
        if not isinstance(self.flc, (T1FLC, IT2FLC)):
            raise ValueError(
                f"JointController.flc = {self.flc!r}: give a T1FLC or an IT2FLC"
            )
        for name in SCALING_NAMES:
            object.__setattr__(self, name,
                               _scaling(getattr(self, name), f"JointController.{name}"))

    @property
    def kind(self) -> str:
        """``"t1"`` or ``"it2"``."""
        return self.flc.kind

    def scaled_inputs(self, z1: Any, z2: Any) -> np.ndarray:
        """Return the clipped fuzzy inputs ``[k1*z1, k2*z2]``, shape ``(..., 2)``.

        Parameters
        ----------
        z1 : array_like
            Position error ``q_ref - q``, rad.
        z2 : array_like
            Velocity error ``dq_ref - dq``, rad/s.
        """
        z1, z2 = np.broadcast_arrays(np.asarray(z1, dtype=float), np.asarray(z2, dtype=float))
        return np.clip(np.stack((self.k1 * z1, self.k2 * z2), axis=-1), -1.0, 1.0)

    def __call__(self, z1: Any, z2: Any,
                 voltage_limit: float = PAPER_PLANT.voltage_limit) -> np.ndarray | float:
        """Return the saturated voltage ``clip(k0*y(x), -limit, limit)``, V.

        Parameters
        ----------
        z1 : array_like
            Position error ``q_ref - q``, rad.
        z2 : array_like
            Velocity error ``dq_ref - dq``, rad/s; broadcast against ``z1``.
        voltage_limit : float
            Saturation, V (default the paper's 40 V; ``math.inf`` for none).

        Returns
        -------
        float or ndarray
            The broadcast shape of ``z1`` and ``z2``.
        """
        limit = _voltage_limit(voltage_limit, "voltage_limit")
        x = self.scaled_inputs(z1, z2)
        u = np.clip(self.k0 * np.asarray(self.flc(x[..., 0], x[..., 1])), -limit, limit)
        return float(u) if u.ndim == 0 else u

    def to_vector(self) -> np.ndarray:
        """Return ``[mf..., k1, k2, k0]`` (15 values for T1, 21 for IT2; section 5)."""
        return np.concatenate((self.flc.to_vector(), [self.k1, self.k2, self.k0]))

    @classmethod
    def from_vector(cls, kind: str, v: Any, *, type_reduction: str = "km",
                    rules: RuleBase = PAPER_RULES) -> JointController:
        """Return the joint controller of a vector ``[mf..., k1, k2, k0]``.

        Parameters
        ----------
        kind : {"t1", "it2"}
            Fuzzy system kind; fixes the length (15 or 21).
        v : sequence of float
            The vector.
        type_reduction : str
            Reducer of an IT2 system (ignored for T1).
        rules : RuleBase
            Rule base of the system.
        """
        return _joint_from_vector(kind, v, "v", type_reduction, rules)


def _joint_from_vector(kind: str, v: Any, where: str, type_reduction: str,
                       rules: RuleBase) -> JointController:
    kind = _kind(kind)
    size = vector_size(kind)
    try:
        items = list(v)
    except TypeError:
        raise ValueError(f"{where} = {v!r}: give a list of {size + 3} numbers") from None
    if len(items) != size + 3:
        raise ValueError(
            f"{where} has {len(items)} values: a {kind} joint controller has {size + 3} "
            f"({size} membership parameters, then k1, k2, k0)"
        )
    mf = check_vector(items[:size], kind, where=where)
    scales = [_scaling(items[size + i], f"{where}[{size + i}] ({name})")
              for i, name in enumerate(SCALING_NAMES)]
    flc: T1FLC | IT2FLC
    if kind == "it2":
        flc = IT2FLC(tuple(mf), rules=rules, type_reduction=type_reduction)
    else:
        flc = T1FLC(tuple(mf), rules=rules)
    return JointController(flc, *scales)


@dataclasses.dataclass(frozen=True)
class FuzzyController:
    """The two-joint fuzzy controller of the paper: one joint controller per link.

    Parameters
    ----------
    joints : (JointController, JointController)
        Joint 1 and joint 2; same kind, rule base and type reducer, so that both
        evaluate in one call.
    voltage_limit : float
        Motor voltage saturation, V (keyword; the paper's 40 V, section 7).
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        Reference feed-forward added to this controller's voltage wherever it runs
        (keyword; :mod:`flexjoint_mj.feedforward`). Default ``"none"``, the paper's.
    integral_gain : (float, float)
        Integral gains of joint 1 and joint 2, V/(rad·s), applied by every closed loop
        after this law (keyword; :mod:`flexjoint_mj.integral`). Default ``(0, 0)``,
        none, the paper's.
    model : PlantParams
        The plant this controller believes in (keyword): the constants of its
        feed-forward, planned start and observer wherever it runs, never the simulated
        plant's (:func:`flexjoint_mj.kinds.files.controller_model`). Default the paper's.
    observer : ObserverSettings or None
        Observer-based feedback (:mod:`flexjoint_mj.observer`): the law acts on the
        observed error from the planned state and the estimated disturbances are
        cancelled; default None, none (the parameter file's ``"observer"``).

    Notes
    -----
    Calling it with ``(q_ref, dq_ref, q, dq)`` returns the two voltages. A NaN in
    the state gives NaN voltages (a closed loop detects a diverged run that way);
    it is not an error here.
    """

    joints: tuple[JointController, JointController]
    voltage_limit: float = dataclasses.field(default=PAPER_PLANT.voltage_limit, kw_only=True)
    feedforward: str = dataclasses.field(default="none", kw_only=True)
    integral_gain: tuple[float, float] = dataclasses.field(default=NO_INTEGRAL, kw_only=True)
    model: PlantParams = dataclasses.field(default=PAPER_PLANT, kw_only=True)
    observer: Any = dataclasses.field(default=None, kw_only=True)
    _params: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _scales: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    _method: int = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            joints = tuple(self.joints)
        except TypeError:
            raise ValueError(
                f"FuzzyController.joints = {self.joints!r}: give a pair of JointController"
            ) from None
        if len(joints) != _JOINTS or not all(isinstance(j, JointController) for j in joints):
            raise ValueError(
                f"FuzzyController.joints = {self.joints!r}: give exactly two "
                "JointController (joint 1, joint 2)"
            )
        first, second = (j.flc for j in joints)
        if first.kind != second.kind:
            raise ValueError(
                f"FuzzyController.joints mix kinds {first.kind!r} and {second.kind!r}: "
                "both joints must be t1 or both it2"
            )
        if first.rules != second.rules:
            raise ValueError(
                "FuzzyController.joints have different rule bases: both joints must use "
                "the same one (they are evaluated together)"
            )
        if (isinstance(first, IT2FLC) and isinstance(second, IT2FLC)
                and first.type_reduction != second.type_reduction):
            raise ValueError(
                f"FuzzyController.joints use type reducers {first.type_reduction!r} and "
                f"{second.type_reduction!r}: both joints must use the same one"
            )
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "voltage_limit",
                           _voltage_limit(self.voltage_limit, "FuzzyController.voltage_limit"))
        object.__setattr__(self, "feedforward", check_feedforward(self.feedforward))
        object.__setattr__(self, "integral_gain", check_integral_gain(self.integral_gain))
        check_plant(self.model)
        params = np.stack([j.flc.to_vector() for j in joints])
        scales = np.array([[j.k1, j.k2, j.k0] for j in joints])
        for array in (params, scales):
            array.flags.writeable = False
        object.__setattr__(self, "_params", params)
        object.__setattr__(self, "_scales", scales)
        method = _method_code(first.type_reduction) if isinstance(first, IT2FLC) else 0
        object.__setattr__(self, "_method", method)

    # -- description ----------------------------------------------------------------

    @property
    def kind(self) -> str:
        """``"t1"`` or ``"it2"``."""
        return self.joints[0].kind

    @property
    def rules(self) -> RuleBase:
        """The rule base both joints use."""
        return self.joints[0].flc.rules

    @property
    def type_reduction(self) -> str | None:
        """The IT2 type reducer, or None for T1."""
        flc = self.joints[0].flc
        return flc.type_reduction if isinstance(flc, IT2FLC) else None

    def options(self) -> dict[str, Any]:
        """Return the settings the swarm does not tune: the rule base and the IT2 reducer."""
        if self.type_reduction is None:
            return {"rules": self.rules}
        return {"type_reduction": self.type_reduction, "rules": self.rules}

    # -- evaluation -----------------------------------------------------------------

    def scaled_inputs(self, q_ref: Any, dq_ref: Any, q: Any, dq: Any) -> np.ndarray:
        """Return the clipped fuzzy inputs ``[..., j, :] = [x1, x2]``, shape ``(..., 2, 2)``.

        Parameters
        ----------
        q_ref, dq_ref : array_like, shape ``(..., 2)``
            Reference link angles (rad) and velocities (rad/s).
        q, dq : array_like, shape ``(..., 2)``
            Measured link angles (rad) and velocities (rad/s).
        """
        z1, z2 = _errors(q_ref, dq_ref, q, dq)
        x = np.stack((self._scales[:, 0] * z1, self._scales[:, 1] * z2), axis=-1)
        return np.clip(x, -1.0, 1.0)

    def __call__(self, q_ref: Any, dq_ref: Any, q: Any, dq: Any) -> np.ndarray:
        """Return the saturated motor voltages, V, shape ``(..., 2)``.

        Parameters
        ----------
        q_ref, dq_ref : array_like, shape ``(..., 2)``
            Reference link angles (rad) and velocities (rad/s).
        q, dq : array_like, shape ``(..., 2)``
            Measured link angles (rad) and velocities (rad/s); all four broadcast.

        Returns
        -------
        ndarray, shape ``(..., 2)``
            ``clip(k0*y, -voltage_limit, voltage_limit)`` per joint. A single step
            (four arrays of shape ``(2,)``) runs the compiled kernel, a batch the
            numpy path; both give the same numbers.
        """
        single = _single_step(q_ref, dq_ref, q, dq)
        if single is not None:
            return self._compiled_step(*single)
        x = self.scaled_inputs(q_ref, dq_ref, q, dq)
        reducer = self.type_reduction
        if reducer is not None:
            y = it2_output(self._params, x[..., 0], x[..., 1], self.rules, reducer)
        else:
            y = t1_output(self._params, x[..., 0], x[..., 1], self.rules)
        return np.clip(self._scales[:, 2] * y, -self.voltage_limit, self.voltage_limit)

    def _compiled_step(self, q_ref: np.ndarray, dq_ref: np.ndarray, q: np.ndarray,
                       dq: np.ndarray) -> np.ndarray:
        from flexjoint_mj.fuzzy import compiled

        out = np.empty(2)
        rules = self.rules
        compiled.controller_voltages(
            self.kind == "it2", self._params, self._scales, self.voltage_limit,
            q_ref, dq_ref, q, dq, rules.antecedent_array, rules.consequent_array,
            self._method, compiled.work_buffer(len(rules)), out)
        return out

    # -- vectors and dicts ---------------------------------------------------------

    def to_vector(self) -> np.ndarray:
        """Return per joint ``[mf..., k1, k2, k0]``, joint 1 first (30 values T1, 42 IT2)."""
        return np.concatenate([j.to_vector() for j in self.joints])

    @classmethod
    def from_vector(cls, kind: str, v: Any, *, type_reduction: str = "km",
                    rules: RuleBase = PAPER_RULES,
                    voltage_limit: float = PAPER_PLANT.voltage_limit) -> FuzzyController:
        """Return the controller of a vector laid out as :meth:`to_vector` writes it.

        Parameters
        ----------
        kind : {"t1", "it2"}
            Fuzzy system kind (30 or 42 values).
        v : sequence of float
            The vector; section 5's parameter count.
        type_reduction : str
            Reducer of IT2 systems (ignored for T1).
        rules : RuleBase
            Rule base of both joints.
        voltage_limit : float
            Saturation, V.

        Raises
        ------
        ValueError
            Naming the entry of ``v`` that is wrong (``v[22] = -0.2 (x1 set N
            sigma): ...``, counted over the whole vector).
        """
        kind = _kind(kind)
        per_joint = vector_size(kind) + 3
        try:
            items = list(v)
        except TypeError:
            raise ValueError(
                f"v = {v!r}: give a list of {_JOINTS * per_joint} numbers") from None
        if len(items) != _JOINTS * per_joint:
            raise ValueError(
                f"v has {len(items)} values: a two-joint {kind} controller has "
                f"{_JOINTS * per_joint} ({per_joint} per joint: membership parameters, "
                "then k1, k2, k0)"
            )
        joints = []
        for j in range(_JOINTS):
            part = items[j * per_joint:(j + 1) * per_joint]
            try:
                joints.append(_joint_from_vector(kind, part, "v", type_reduction, rules))
            except ValueError as error:
                raise ValueError(_shift_index(str(error), j * per_joint)) from None
        first, second = joints
        return cls((first, second), voltage_limit=voltage_limit)

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form (contract): ``{"controller", "joints": [...]}``.

        ``"type_reduction"`` and ``"voltage_limit"`` are added only when they are
        not the defaults (``"km"``, 40 V), so that a file round-trips exactly.
        """
        data: dict[str, Any] = {
            "controller": self.kind,
            "joints": [
                {"mf": [float(x) for x in j.flc.to_vector()],
                 "k1": j.k1, "k2": j.k2, "k0": j.k0}
                for j in self.joints
            ],
        }
        if self.type_reduction not in (None, "km"):
            data["type_reduction"] = self.type_reduction
        if self.voltage_limit != PAPER_PLANT.voltage_limit:
            data["voltage_limit"] = self.voltage_limit
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *,
                  rules: RuleBase = PAPER_RULES) -> FuzzyController:
        """Return the controller of a parameter-file dict (inverse of :meth:`to_dict`).

        Raises
        ------
        ValueError
            Naming the JSON location of the problem, e.g.
            ``joints[1].mf[4] = -0.2 (x1 set Z sigma_lower): sigma must be > 0``.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"the parameter file holds {type(data).__name__}: expected an "
                             "object {\"controller\": ..., \"joints\": [...]}")
        known = {"controller", "joints", "type_reduction", "voltage_limit"}
        unknown = sorted(str(key) for key in set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown key(s) {', '.join(repr(k) for k in unknown)}: a fuzzy "
                f"controller file has {', '.join(sorted(known))}"
            )
        if "controller" not in data:
            raise ValueError("missing key 'controller' (\"t1\" or \"it2\")")
        kind = data["controller"]
        if kind not in FLC_CLASSES:
            raise ValueError(f"controller = {kind!r}: not a fuzzy controller kind; use "
                             f"{' or '.join(repr(k) for k in FLC_CLASSES)}")
        type_reduction = data.get("type_reduction", "km")
        if kind == "t1" and "type_reduction" in data:
            raise ValueError("type_reduction is given for a t1 controller: only it2 has one")
        check_type_reduction(type_reduction)
        voltage_limit = _voltage_limit(data.get("voltage_limit", PAPER_PLANT.voltage_limit),
                                       "voltage_limit")
        if "joints" not in data:
            raise ValueError("missing key 'joints' (a list of two joint objects)")
        joints_data = data["joints"]
        if not isinstance(joints_data, Sequence) or isinstance(joints_data, (str, bytes)):
            raise ValueError(f"joints = {joints_data!r}: must be a list of two objects")
        if len(joints_data) != _JOINTS:
            raise ValueError(f"joints has {len(joints_data)} entries: must have 2 "
                             "(joint 1, joint 2)")
        joints = []
        for j, joint in enumerate(joints_data):
            where = f"joints[{j}]"
            if not isinstance(joint, Mapping):
                raise ValueError(f"{where} = {joint!r}: must be an object with mf, k1, k2, k0")
            expected = {"mf", *SCALING_NAMES}
            unknown = sorted(str(key) for key in set(joint) - expected)
            if unknown:
                raise ValueError(f"{where}: unknown key(s) "
                                 f"{', '.join(repr(k) for k in unknown)}; expected mf, k1, k2, k0")
            for key in ("mf", *SCALING_NAMES):
                if key not in joint:
                    raise ValueError(f"{where}: missing key {key!r}")
            mf = check_vector(joint["mf"], kind, where=f"{where}.mf")
            scales = [_scaling(joint[name], f"{where}.{name}") for name in SCALING_NAMES]
            flc: T1FLC | IT2FLC
            if kind == "it2":
                flc = IT2FLC(tuple(mf), rules=rules, type_reduction=type_reduction)
            else:
                flc = T1FLC(tuple(mf), rules=rules)
            joints.append(JointController(flc, *scales))
        first, second = joints
        return cls((first, second), voltage_limit=voltage_limit)


def _method_code(type_reduction: str) -> int:
    # The kernels number the reducers in TYPE_REDUCERS order (compiled.METHOD_CODES);
    # looked up here so that numba is imported only when a single step needs it.
    return TYPE_REDUCERS.index(type_reduction)


def _shift_index(message: str, offset: int) -> str:
    """Renumber ``v[i]`` in a per-joint message as the whole vector's ``v[i + offset]``."""
    return re.sub(r"\bv\[(\d+)\]", lambda m: f"v[{int(m.group(1)) + offset}]", message)


def _errors(q_ref: Any, dq_ref: Any, q: Any, dq: Any) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity errors ``(..., 2)`` (eq. 32-33), checked for the joints axis."""
    arrays = [np.asarray(a, dtype=float) for a in (q_ref, dq_ref, q, dq)]
    for name, array in zip(("q_ref", "dq_ref", "q", "dq"), arrays, strict=True):
        if array.ndim == 0 or array.shape[-1] != _JOINTS:
            raise ValueError(
                f"{name} has shape {array.shape}: the last axis must hold the 2 joints"
            )
    try:
        q_ref, dq_ref, q, dq = np.broadcast_arrays(*arrays)
    except ValueError:
        raise ValueError(
            "q_ref, dq_ref, q, dq have shapes "
            f"{', '.join(str(a.shape) for a in arrays)}, which do not broadcast"
        ) from None
    return q_ref - q, dq_ref - dq


def _single_step(q_ref: Any, dq_ref: Any, q: Any, dq: Any
                 ) -> tuple[np.ndarray, ...] | None:
    """The four arrays as float64 ``(2,)`` if this is one unbatched step, else None."""
    arrays = []
    for a in (q_ref, dq_ref, q, dq):
        if not (type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (2,)):
            a = np.asarray(a, dtype=float)
            if a.shape != (2,):
                return None
        arrays.append(a)
    return tuple(arrays)
