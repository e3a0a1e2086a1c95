"""Which constants a fit moves, and how they map to and from :class:`PlantParams`.

A fit moves per-joint constants of :class:`~flexjoint_mj.params.PlantParams`, one
scalar per field and joint (a :class:`Term`); every other constant keeps the value of
the base plant (a plant file's, or the paper's). The solver works on scaled values
``z = p / scale`` with ``scale`` the base plant's value, so every unknown is of order
one whatever its unit, and the bounds keep each constant in its physical range.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from flexjoint_mj.params import PAPER_PLANT, PER_JOINT_FIELDS, PlantParams

__all__ = ["Term", "terms_of", "parse_fit", "DEFAULT_CANDIDATES", "FITTABLE", "Terms",
           "GEOMETRY", "ELECTRICAL", "with_values"]

GEOMETRY = ("l", "lc", "r")
"""Lengths, centres of mass and gear ratios: what a builder knows exactly, never fitted."""

FITTABLE = tuple(name for name in PER_JOINT_FIELDS if name not in GEOMETRY)
"""Per-joint constants ``--fit`` may name."""

DEFAULT_CANDIDATES = ("m", "I", "b", "c", "J", "B", "K")
"""What the default fit tries: the mechanical constants datasheets rarely give. The
electrical ones (R, L, Km, Kb) a motor's datasheet gives; the geometry is known."""

ELECTRICAL = ("R", "L", "Km", "Kb")
"""The armature's constants: fitting one of them is what the current channels are
compared for (:class:`flexjoint_mj.identification.fit.OutputError`)."""

# Constants that may be zero (friction); the others are strictly positive.
_NON_NEGATIVE = ("b", "c", "B")


@dataclasses.dataclass(frozen=True)
class Term:
    """One fitted scalar: a per-joint field of PlantParams for one joint.

    Attributes
    ----------
    field : str
        The PlantParams field.
    joint : int
        0 for joint 1, 1 for joint 2.
    """

    field: str
    joint: int

    @property
    def label(self) -> str:
        """``"K[joint 1]"``, as messages and reports name it."""
        return f"{self.field}[joint {self.joint + 1}]"

    @property
    def non_negative(self) -> bool:
        """Whether zero is a physical value (friction, damping)."""
        return self.field in _NON_NEGATIVE


def terms_of(fields: Iterable[str]) -> tuple[Term, ...]:
    """Return both joints' terms of each field, in the order given.

    Parameters
    ----------
    fields : iterable of str
        PlantParams per-joint field names (:data:`FITTABLE`).

    Returns
    -------
    tuple of Term
    """
    return tuple(Term(field, joint) for field in fields for joint in (0, 1))


def parse_fit(text: str) -> tuple[str, ...]:
    """Return the fields of a ``--fit NAME[,NAME...]`` value, checked.

    Parameters
    ----------
    text : str
        Comma-separated field names.

    Returns
    -------
    tuple of str

    Raises
    ------
    ValueError
        For an empty list, an unknown or geometric field, or a field named twice.
    """
    names = tuple(name.strip() for name in text.split(","))
    for name in names:
        if name in GEOMETRY:
            raise ValueError(f"--fit {text}: {name} is geometry (lengths, centres of mass, "
                             "gear ratios), which a builder knows; set it in --plant-params")
        if name not in FITTABLE:
            raise ValueError(f"--fit {text}: unknown constant {name!r}; choose from "
                             f"{', '.join(FITTABLE)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--fit {text}: a constant is named twice")
    return names


def with_values(base: PlantParams, values: dict) -> PlantParams:
    """Return ``base`` with some joints' constants replaced.

    Parameters
    ----------
    base : PlantParams
        The plant to copy.
    values : dict of (str, int) to float
        ``(field, joint) -> value`` (joint 0 or 1), in the field's unit.

    Returns
    -------
    PlantParams
    """
    pairs = {}
    for (field, joint), value in values.items():
        pair = list(pairs.get(field, getattr(base, field)))
        pair[joint] = float(value)
        pairs[field] = tuple(pair)
    return base.replace(**pairs)


@dataclasses.dataclass(frozen=True)
class Terms:
    """The fitted terms against a base plant: scaling, bounds and the map to plants.

    Attributes
    ----------
    terms : tuple of Term
        What is fitted.
    base : PlantParams
        The plant whose other constants are kept.
    """

    terms: tuple[Term, ...]
    base: PlantParams = PAPER_PLANT

    @property
    def size(self) -> int:
        """Number of fitted scalars."""
        return len(self.terms)

    @property
    def labels(self) -> tuple[str, ...]:
        """Each term's label."""
        return tuple(term.label for term in self.terms)

    @property
    def scale(self) -> np.ndarray:
        """Each term's scale: the base plant's value, or the paper's where that is zero."""
        out = []
        for term in self.terms:
            value = abs(getattr(self.base, term.field)[term.joint])
            if value == 0.0:
                value = abs(getattr(PAPER_PLANT, term.field)[term.joint]) or 1.0
            out.append(value)
        return np.array(out)

    def values(self, params: PlantParams) -> np.ndarray:
        """Return the fitted terms' values in ``params``, in their units."""
        return np.array([getattr(params, t.field)[t.joint] for t in self.terms])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the scaled bounds: ``[0, 100]`` for friction, ``[1e-3, 100]`` otherwise."""
        lower = np.array([0.0 if t.non_negative else 1e-3 for t in self.terms])
        return lower, np.full(self.size, 100.0)

    def plant(self, values: Sequence[float]) -> PlantParams:
        """Return the base plant with the terms set to ``values`` (their units)."""
        return with_values(self.base, {(t.field, t.joint): v
                                       for t, v in zip(self.terms, values, strict=True)})

    @property
    def electrical(self) -> bool:
        """Whether any fitted term is one of :data:`ELECTRICAL`."""
        return any(t.field in ELECTRICAL for t in self.terms)

    def subset(self, keep: Sequence[int]) -> Terms:
        """Return the terms at the indices ``keep``, against the same base."""
        return Terms(tuple(self.terms[i] for i in keep), self.base)

    def with_base(self, base: PlantParams) -> Terms:
        """Return the same terms against another base plant."""
        return Terms(self.terms, base)
