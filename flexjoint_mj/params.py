"""Physical constants of the electrically driven two-link flexible-joint robot.

Every number comes from the paper (Tables 1 and 2) or from the decisions recorded
in docs/paper-corrections.md; the analytic model, the MJCF model and the MuJoCo
plant all read them from here. Field names follow the paper's symbols so that the
equations read the same in code and on paper; units are given beside each field.

Per-joint quantities are pairs ``(joint 1, joint 2)``. A scalar given to the
constructor is used for both joints, so ``PlantParams(R=2.0)`` changes both motors.

A *plant file* (:func:`read_plant_file`, the commands' ``--plant-params``) is a JSON
object of these field names, pairs as two-element lists; a field left out keeps the
paper's value (docs/file-formats.md).
"""

from __future__ import annotations

import dataclasses
import json
import numbers
import os
from collections.abc import Mapping
from typing import Any

from flexjoint_mj.signals import as_finite

__all__ = ["PlantParams", "PAPER_PLANT", "PER_JOINT_FIELDS", "read_plant_file", "plant_from_data",
           "plant_file_data", "check_plant"]

Pair = tuple[float, float]

# Fields that hold one value per joint (links, friction, motors, transmission).
PER_JOINT_FIELDS = (
    "m", "l", "lc", "I", "b", "c",
    "R", "L", "Kb", "Km", "J", "B", "r", "K",
)
# Per-joint fields that must be strictly positive; friction may be zero.
_POSITIVE_FIELDS = ("m", "l", "lc", "I", "R", "L", "Kb", "Km", "J", "r", "K")
_NON_NEGATIVE_FIELDS = ("b", "c", "B")


@dataclasses.dataclass(frozen=True)
class PlantParams:
    """Constants of the robot, its transmissions and its DC motors (SI units).

    Attributes
    ----------
    m : tuple of float
        Link masses, kg (Table 1).
    l : tuple of float
        Link lengths, m (Table 1).
    lc : tuple of float
        Distance from joint i to the centre of mass of link i, m (Table 1).
    I : tuple of float
        Link moments of inertia about their centres of mass, kg·m² (Table 1).
    b : tuple of float
        Viscous friction on the link joints, N·m·s/rad (Table 1).
    c : tuple of float
        Coulomb friction on the link joints, N·m (Table 1).
    R : tuple of float
        Armature resistances, Ω (Table 2).
    L : tuple of float
        Armature inductances, H (Table 2).
    Kb : tuple of float
        Back-emf constants, V·s/rad (Table 2).
    Km : tuple of float
        Torque constants, N·m/A. Not in the paper; equal to ``Kb`` in SI units.
    J : tuple of float
        Rotor inertias about their axes, kg·m² (Table 2).
    B : tuple of float
        Rotor viscous damping, N·m·s/rad (Table 2).
    r : gear ratios, link angle per rotor angle (Table 2); the spring stretch of
        joint i is ``r_i * qm_i - q_i``.
    K : tuple of float
        Joint (transmission) stiffness, N·m/rad (Table 2).
    g : gravitational acceleration, m/s². Angles are measured from the horizontal
        and a positive angle raises the link.
    voltage_limit : float
        Motor voltage saturation, V (section 7: ±40 V).
    coulomb_eps : velocity scale of the smoothed Coulomb friction
        ``c * tanh(v / coulomb_eps)``, rad/s; ``0`` means the exact ``c * sign(v)``.
    """

    m: Pair = (1.0, 2.0)  # kg, Table 1
    l: Pair = (1.0, 1.0)  # m, Table 1
    lc: Pair = (0.5, 0.5)  # m, Table 1
    I: Pair = (0.12, 0.25)  # kg·m², Table 1
    b: Pair = (1.0, 1.0)  # N·m·s/rad, Table 1
    c: Pair = (5.0, 5.0)  # N·m, Table 1
    R: Pair = (1.6, 1.6)  # Ω, Table 2
    L: Pair = (0.001, 0.001)  # H, Table 2
    Kb: Pair = (0.26, 0.26)  # V·s/rad, Table 2
    Km: Pair = (0.26, 0.26)  # N·m/A, = Kb (not given in the paper; docs/paper-corrections.md)
    J: Pair = (0.0002, 0.0002)  # kg·m², Table 2
    B: Pair = (0.001, 0.001)  # N·m·s/rad, Table 2
    r: Pair = (0.02, 0.02)  # Table 2
    K: Pair = (500.0, 500.0)  # N·m/rad, Table 2
    g: float = 9.81  # m/s²
    voltage_limit: float = 40.0  # V, section 7
    coulomb_eps: float = 1e-3  # rad/s, docs/model.md (0 = exact sign)

    def __post_init__(self) -> None:
        for name in PER_JOINT_FIELDS:
            object.__setattr__(self, name, _as_pair(name, getattr(self, name)))
        for name in ("g", "voltage_limit", "coulomb_eps"):
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        for name in _POSITIVE_FIELDS:
            for joint, value in enumerate(getattr(self, name), start=1):
                if not value > 0.0:
                    raise ValueError(
                        f"PlantParams.{name}[joint {joint}] = {value!r}: must be > 0"
                    )
        for name in _NON_NEGATIVE_FIELDS:
            for joint, value in enumerate(getattr(self, name), start=1):
                if not value >= 0.0:
                    raise ValueError(
                        f"PlantParams.{name}[joint {joint}] = {value!r}: must be >= 0"
                    )
        if self.g < 0.0:
            raise ValueError(f"PlantParams.g = {self.g!r}: must be >= 0")
        if not self.voltage_limit > 0.0:
            raise ValueError(
                f"PlantParams.voltage_limit = {self.voltage_limit!r}: must be > 0"
            )
        if self.coulomb_eps < 0.0:
            raise ValueError(
                f"PlantParams.coulomb_eps = {self.coulomb_eps!r}: must be >= 0 "
                "(0 selects the exact sign function)"
            )

    def replace(self, **changes: Any) -> PlantParams:
        """Return a copy with the given fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the constants as a JSON-ready dict (pairs become lists)."""
        return {
            f.name: list(getattr(self, f.name))
            if f.name in PER_JOINT_FIELDS
            else getattr(self, f.name)
            for f in dataclasses.fields(self)
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlantParams:
        """Build from a dict such as :meth:`to_dict` writes; unknown keys are refused."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown plant parameter(s) {', '.join(unknown)}; "
                f"known: {', '.join(sorted(known))}"
            )
        return cls(**dict(data))


def _as_float(name: str, value: Any) -> float:
    return as_finite(f"PlantParams.{name}", value)


def _as_pair(name: str, value: Any) -> Pair:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = (value, value)
    if isinstance(value, (str, bytes)):
        raise ValueError(f"PlantParams.{name} = {value!r}: not a number; give one number or a "
                         "pair (joint 1, joint 2)")
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(
            f"PlantParams.{name} = {value!r}: give one number or a pair (joint 1, joint 2)"
        ) from None
    if len(items) != 2:
        raise ValueError(
            f"PlantParams.{name} has {len(items)} values: give one number or a pair "
            "(joint 1, joint 2)"
        )
    first = _as_float(f"{name}[joint 1]", items[0])
    second = _as_float(f"{name}[joint 2]", items[1])
    return (first, second)


def read_plant_file(path: str | os.PathLike) -> PlantParams:
    """Return the plant a plant file describes (fields left out keep the paper's values).

    Parameters
    ----------
    path : str or path-like
        A JSON object of :class:`PlantParams` field names, each per-joint field a
        two-element list ``[joint 1, joint 2]`` (or one number for both joints), each
        scalar field a number.

    Returns
    -------
    PlantParams
        Validated as any :class:`PlantParams` (masses, lengths, inertias, electrical
        constants, gear ratios and stiffnesses > 0; friction and damping >= 0; finite).

    Raises
    ------
    ValueError
        One line naming the file and what is wrong with it: unreadable, not JSON, not an
        object, a field twice, an unknown field, a value that is not a number, a pair of
        the wrong length, or a constant out of its range.
    """
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except OSError as error:
        raise ValueError(f"plant file {path}: cannot read it ({error.strerror})") from None

    def refuse_repeats(pairs):
        names = [name for name, _ in pairs]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ValueError(f"gives {', '.join(repeated)} more than once")
        return dict(pairs)

    def refuse_constant(token):
        raise ValueError(f"{token} is not a finite number")

    try:
        data = json.loads(text, object_pairs_hook=refuse_repeats, parse_constant=refuse_constant)
    except json.JSONDecodeError as error:
        raise ValueError(f"plant file {path}: not valid JSON ({error.msg} at line "
                         f"{error.lineno}, column {error.colno})") from None
    except ValueError as error:
        raise ValueError(f"plant file {path}: {error}") from None
    try:
        return plant_from_data(data)
    except ValueError as error:
        raise ValueError(f"plant file {path}: {error}") from None


def plant_from_data(data: Any) -> PlantParams:
    """Return the plant a decoded plant-file object describes (the checks of a plant file).

    The one reading of a plant file's content: :func:`read_plant_file` after decoding
    the file, and a controller parameter file's ``"model"``
    (:mod:`flexjoint_mj.kinds.files`).

    Parameters
    ----------
    data : object
        The decoded JSON: an object of :class:`PlantParams` field names, pairs as
        two-element lists (or one number for both joints); a field left out keeps the
        paper's value.

    Returns
    -------
    PlantParams

    Raises
    ------
    ValueError
        One line saying what is wrong: not an object, an unknown field, a value that is
        not a number, a pair of the wrong length, or a constant out of its range.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"holds a JSON {type(data).__name__}; give an "
                         "object of PlantParams fields, e.g. {\"m\": [1.0, 3.0]}")
    known = {f.name for f in dataclasses.fields(PlantParams)}
    for name, value in data.items():
        if name not in known:
            continue  # PlantParams.from_dict names every unknown field at once
        if name in PER_JOINT_FIELDS and isinstance(value, list) and len(value) != 2:
            raise ValueError(f"{name} has {len(value)} values; give [joint 1, joint 2]")
        if name not in PER_JOINT_FIELDS and isinstance(value, (list, dict)):
            raise ValueError(f"{name} is one number for the plant, not {json.dumps(value)}")
    return PlantParams.from_dict(data)


PAPER_PLANT = PlantParams()


def plant_file_data(params: PlantParams) -> dict[str, Any]:
    """Return the plant-file object of ``params``: the fields that differ from the paper's.

    What :func:`plant_from_data` (and :func:`read_plant_file` of the file written from
    it) reads back as ``params`` exactly: a field left out keeps the paper's value, and
    JSON keeps every float64. The paper's plant is ``{}``.

    Parameters
    ----------
    params : PlantParams
        The plant.

    Returns
    -------
    dict
        Field name to value (pairs as two-element lists), in the field order.
    """
    paper = PAPER_PLANT.to_dict()
    return {name: value for name, value in check_plant(params).to_dict().items()
            if value != paper[name]}


def check_plant(value: Any, name: str = "model") -> PlantParams:
    """Return ``value`` if it is a :class:`PlantParams`.

    Parameters
    ----------
    value : object
        What was given.
    name : str
        Its name in the message.

    Raises
    ------
    ValueError
        If it is anything else (a plant file's path must be read first:
        :func:`read_plant_file`).
    """
    if not isinstance(value, PlantParams):
        raise ValueError(f"{name} is a {type(value).__name__}: give PlantParams (a plant "
                         "file reads into one with flexjoint_mj.params.read_plant_file)")
    return value
