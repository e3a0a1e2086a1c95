"""The coordinates a particle swarm moves, and their maps to controller vectors.

A controller of any kind is a flat vector (its kind's contract layout, joint 1's
block then joint 2's). Not every vector is a valid controller, and valid gains may
span decades, so the swarm moves in the unit box ``[0, 1]^dims``, one coordinate per
vector entry, which a *search space* maps onto valid vectors only. Every kind
provides its own (``ControllerKind.search_space``); :func:`search_space` asks the
registry for it. A search space offers ``kind``, ``dims``, ``lower``, ``upper``
(zeros and ones), ``names`` (one per coordinate), ``decode(z)``, ``encode(v)``,
``contains(v)`` and ``ranges()`` (the ranges it was built with, JSON-ready).

This module has the generic pieces: the affine and logarithmic maps of one
coordinate, and :class:`ParameterBox`, the space of a kind whose parameters are
independent numbers, each in its own range on a linear or log scale (the PD
baseline; most plug-ins). The fuzzy kinds' structured space (ordered means, nested
widths) is :class:`flexjoint_mj.fuzzy.search.FuzzySearchSpace`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "UnitBox",
    "Coordinate",
    "ParameterBox",
    "search_space",
    "as_range",
    "check_points",
    "affine_decode",
    "affine_encode",
    "log_decode",
    "log_encode",
]

_JOINTS = 2


def search_space(kind: str, **ranges: tuple[float, float]) -> Any:
    """Return the search space of a registered controller kind.

    Parameters
    ----------
    kind : str
        Controller kind (``"t1"``, ``"it2"``, ``"pd"`` or a plug-in's).
    **ranges : (float, float)
        Other ranges than the kind's defaults, by the names its space takes
        (``gain_range=(1e-2, 1e2)``, ``kp_range=(1.0, 100.0)``, ...).

    Returns
    -------
    search space
        See the module docstring.
    """
    from flexjoint_mj.kinds.registry import get_kind

    return get_kind(kind).search_space(**ranges)


def as_range(owner: str, name: str, value: Sequence[float]) -> tuple[float, float]:
    """Return ``value`` as a finite pair ``(low, high)`` with ``low < high``.

    Raises
    ------
    ValueError
        Naming ``owner.name`` when it is not such a pair.
    """
    try:
        low, high = (float(item) for item in value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} = {value!r}: give a pair (low, high)") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"{owner}.{name} = ({low!r}, {high!r}): needs finite low < high")
    return (low, high)


def check_points(z: Any, dims: int, names: Sequence[str], what: str) -> np.ndarray:
    """Return points ``z`` of shape ``(..., dims)`` checked to lie in the unit box.

    Parameters
    ----------
    z : array_like
        Points, dimensionless.
    dims : int
        Coordinates per point.
    names : sequence of str
        Coordinate names, for the message.
    what : str
        The space, for the message (``"the t1 search space"``).

    Raises
    ------
    ValueError
        If the shape is wrong or a coordinate lies outside ``[0, 1]`` (NaN included).
    """
    z = np.asarray(z, dtype=float)
    if z.ndim == 0 or z.shape[-1] != dims:
        raise ValueError(
            f"z has shape {z.shape}: the last axis must have the {dims} coordinates of {what}"
        )
    bad = ~((z >= 0.0) & (z <= 1.0))  # also catches NaN
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"z{list(index)} = {z[index]!r} ({names[index[-1]]}): "
            "coordinates must lie in the unit box [0, 1]"
        )
    return z


def affine_decode(z: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """Map unit coordinates onto ``[low, high]`` linearly."""
    low, high = bounds
    return low + z * (high - low)


def affine_encode(value: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """Inverse of :func:`affine_decode`."""
    low, high = bounds
    return (value - low) / (high - low)


def log_decode(z: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """Map unit coordinates onto ``[low, high]`` on a log scale (``low > 0``)."""
    low, high = math.log10(bounds[0]), math.log10(bounds[1])
    return 10.0 ** (low + z * (high - low))


def log_encode(value: np.ndarray, bounds: tuple[float, float], what: str) -> np.ndarray:
    """Inverse of :func:`log_decode`; ``ValueError`` naming ``what`` for values <= 0."""
    if np.any(value <= 0.0):
        raise ValueError(f"{what} must be > 0 to lie on a log scale")
    low, high = math.log10(bounds[0]), math.log10(bounds[1])
    return (np.log10(value) - low) / (high - low)


class UnitBox:
    """What every search space shares: the unit box of its ``dims`` coordinates.

    A subclass provides ``dims`` and ``encode``.
    """

    @property
    def dims(self) -> int:
        """Coordinates of the box (the subclass's count)."""
        raise NotImplementedError

    def encode(self, vectors: Any) -> np.ndarray:
        """Return the unit-box coordinates of controller vectors (the subclass's map)."""
        raise NotImplementedError

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of the swarm's box, shape ``(dims,)`` (all zeros)."""
        return np.zeros(self.dims)

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of the swarm's box, shape ``(dims,)`` (all ones)."""
        return np.ones(self.dims)

    def contains(self, vectors: Any) -> np.ndarray:
        """Return whether each vector lies inside this space's box, shape ``(...)``."""
        z = self.encode(vectors)
        # Rounding of log10 and of the affine maps moves a boundary point by a few ulps.
        slack = 1e-12
        return np.all((z >= -slack) & (z <= 1.0 + slack), axis=-1)


@dataclasses.dataclass(frozen=True)
class Coordinate:
    """One parameter of a joint and the range the swarm searches it in.

    Attributes
    ----------
    name : str
        The parameter's name in the kind's vector (``"kp"``).
    low, high : float
        The range, in the parameter's unit; ``low > 0`` on a log scale.
    log : bool
        Search log-uniformly (gains spanning decades) rather than linearly.
    """

    name: str
    low: float
    high: float
    log: bool = True

    def __post_init__(self) -> None:
        low, high = as_range("Coordinate", self.name, (self.low, self.high))
        if self.log and not low > 0.0:
            raise ValueError(f"Coordinate {self.name!r} starts at {low!r}: a log scale "
                             "needs a positive lower end")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "log", bool(self.log))

    @property
    def bounds(self) -> tuple[float, float]:
        """``(low, high)``."""
        return (self.low, self.high)

    @property
    def label(self) -> str:
        """Coordinate name as the swarm sees it (``"log10_kp"`` on a log scale)."""
        return f"log10_{self.name}" if self.log else self.name


@dataclasses.dataclass(frozen=True)
class ParameterBox(UnitBox):
    """The search space of a kind whose joint parameters are independent numbers.

    Coordinate ``i`` of joint ``j`` maps to vector entry ``j * P + i`` (``P`` per-joint
    parameters), linearly or log-uniformly onto its range; both joints share the ranges.

    Parameters
    ----------
    kind : str
        The controller kind.
    coordinates : tuple of Coordinate
        One joint's parameters in vector order.
    """

    kind: str
    coordinates: tuple[Coordinate, ...]

    def __post_init__(self) -> None:
        coordinates = tuple(self.coordinates)
        if not coordinates or not all(isinstance(c, Coordinate) for c in coordinates):
            raise ValueError("ParameterBox.coordinates: give one Coordinate per joint parameter")
        object.__setattr__(self, "coordinates", coordinates)

    def with_ranges(self, **ranges: tuple[float, float]) -> ParameterBox:
        """Return the box with other ranges, given as ``<name>_range=(low, high)``."""
        by_name = {f"{c.name}_range": c for c in self.coordinates}
        unknown = sorted(set(ranges) - set(by_name))
        if unknown:
            raise ValueError(f"the {self.kind} search space has no {', '.join(unknown)}; "
                             f"its ranges: {', '.join(by_name)}")
        coordinates = tuple(
            dataclasses.replace(c, low=ranges[key][0], high=ranges[key][1])
            if (key := f"{c.name}_range") in ranges else c for c in self.coordinates)
        return dataclasses.replace(self, coordinates=coordinates)

    @property
    def dims(self) -> int:
        """Number of coordinates (equal to the controller vector's length)."""
        return _JOINTS * len(self.coordinates)


    @property
    def names(self) -> tuple[str, ...]:
        """Names of the coordinates in order, e.g. ``"j1.log10_kp"``."""
        return tuple(f"j{joint}.{c.label}" for joint in range(1, _JOINTS + 1)
                     for c in self.coordinates)

    def ranges(self) -> dict[str, list[float]]:
        """Return the ranges by name (``{"kp_range": [0.1, 1000.0], ...}``), JSON-ready."""
        return {f"{c.name}_range": [c.low, c.high] for c in self.coordinates}

    def decode(self, z: Any) -> np.ndarray:
        """Return the controller vectors at unit-box points ``z`` (..., dims)."""
        z = check_points(z, self.dims, self.names, f"the {self.kind} search space")
        out = np.empty_like(z)
        step = len(self.coordinates)
        for i, c in enumerate(self.coordinates):
            decode = log_decode if c.log else affine_decode
            out[..., i::step] = decode(z[..., i::step], c.bounds)
        return out

    def encode(self, vectors: Any) -> np.ndarray:
        """Return the unit-box points of controller ``vectors`` (inverse of :meth:`decode`).

        A vector outside the ranges maps outside ``[0, 1]`` (see :meth:`contains`).

        Raises
        ------
        ValueError
            If the shape is wrong, a value is not finite, or a log-scale one is <= 0.
        """
        v = np.asarray(vectors, dtype=float)
        if v.ndim == 0 or v.shape[-1] != self.dims:
            raise ValueError(f"vectors have shape {v.shape}: the last axis must hold the "
                             f"{self.dims} values of a {self.kind} controller")
        if not np.all(np.isfinite(v)):
            raise ValueError("vectors contain NaN or infinity: every value must be finite")
        out = np.empty_like(v)
        step = len(self.coordinates)
        for i, c in enumerate(self.coordinates):
            if c.log:
                out[..., i::step] = log_encode(v[..., i::step], c.bounds,
                                               f"{self.kind} parameter {c.name}")
            else:
                out[..., i::step] = affine_encode(v[..., i::step], c.bounds)
        return out

