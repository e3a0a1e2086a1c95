"""Section 6: the controller as a variable-gain PD law, and its sufficient conditions.

The TSK output is an identity in the rule coefficients (eq. 27-30):
``y(x) = C1(x)*x1 + C2(x)*x2 + C0(x)``, where each ``C`` is the firing-weighted
average of one coefficient (``a1``, ``a2``, ``a0``) of the rules. For interval
type 2 the weights are those of ``yl`` and of ``yr`` (the upper firing below the
switch point and the lower above it, eq. 25-26) and ``C = (C_l + C_r) / 2``; for
type 1 they are the normalised firing strengths. ``x`` is the clipped input.

Section 6 then gives sufficient conditions for stability: ``C1 > 0``,
``C2 > 0``, ``x1*C0 > 0`` and, from eq. 45, ``k0*C0*x1 >= |x1|*u_max``, with
``k0 = u_max / c0,max`` (eq. 48). :func:`check_stability` evaluates them on a grid
of the input square and reports where they fail. The conditions that involve
``x1*C0`` say nothing at ``x1 = 0`` (both sides vanish), so they are checked on
the points with ``x1 != 0`` only.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import numpy as np

from flexjoint_mj.fuzzy.controller import FuzzyController, JointController
from flexjoint_mj.fuzzy.inference import it2_weights, t1_weights
from flexjoint_mj.fuzzy.rules import PAPER_RULES, RuleBase
from flexjoint_mj.fuzzy.systems import IT2FLC, T1FLC
from flexjoint_mj.fuzzy.type_reduction import check_type_reduction, exact_switch_points
from flexjoint_mj.params import PAPER_PLANT

__all__ = [
    "t1_decomposition",
    "it2_decomposition",
    "decomposition",
    "ConditionCheck",
    "JointStability",
    "StabilityReport",
    "check_stability",
]


def _averages(rules: RuleBase, weights: np.ndarray) -> np.ndarray:
    """Weighted averages of (a1, a2, a0) over rules, ``(3, batch)``, for weights ``(rules, batch)``.
    """
    return (rules.consequent_array.T @ weights) / np.sum(weights, axis=0)


def t1_decomposition(mf: Any, x1: Any, x2: Any, rules: RuleBase = PAPER_RULES
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(C1, C2, C0)`` of a type-1 system (eq. 27-30 with normalised firing).

    Parameters
    ----------
    mf : array_like, shape ``(..., 12)``
        Type-1 membership parameters.
    x1, x2 : array_like
        Normalised inputs; clipped to [-1, 1], and the identity
        ``y = C1*x1 + C2*x2 + C0`` holds for the clipped values.
    rules : RuleBase
        Rule base.

    Returns
    -------
    (ndarray, ndarray, ndarray)
        Each the broadcast shape of ``mf[..., 0]``, ``x1`` and ``x2``.
    """
    firing, _, _, shape = t1_weights(mf, x1, x2, rules)
    c = _averages(rules, firing)
    return c[0].reshape(shape), c[1].reshape(shape), c[2].reshape(shape)


def it2_decomposition(mf: Any, x1: Any, x2: Any, rules: RuleBase = PAPER_RULES,
                      type_reduction: str = "exact"
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(C1, C2, C0)`` of an interval type-2 system (eq. 27-30).

    Parameters
    ----------
    mf : array_like, shape ``(..., 18)``
        Interval type-2 membership parameters.
    x1, x2 : array_like
        Normalised inputs, clipped to [-1, 1] (the identity holds for the clipped
        values).
    rules : RuleBase
        Rule base.
    type_reduction : str
        ``"nie-tan"`` decomposes Nie and Tan's output (weights ``fl + fu``); any
        other reducer gives the centre-of-sets output, whose switch points are
        found exactly.

    Returns
    -------
    (ndarray, ndarray, ndarray)
        Each the broadcast shape of ``mf[..., 0]``, ``x1`` and ``x2``.
    """
    check_type_reduction(type_reduction)
    table, _, shape = it2_weights(mf, x1, x2, rules)
    if type_reduction == "nie-tan":
        c = _averages(rules, table[1] + table[2])
    else:
        # The weightings of yl (upper firing on the sorted rules up to its switch
        # point, eq. 16) and of yr (upper from its switch point on, eq. 17 corrected),
        # taken from the enumeration itself: re-deriving them by comparing consequents
        # with yl and yr would misplace a rule whose consequent equals an end to rounding.
        ordered, order, left_k, right_k = exact_switch_points(table)
        fl, fu = ordered[1], ordered[2]
        index = np.arange(len(rules))[:, None]
        left = np.where(index <= left_k, fu, fl)
        right = np.where(index >= right_k, fu, fl)
        coefficients = rules.consequent_array[order]  # (rules, batch, 3), sorted order
        c = 0.5 * (_sorted_averages(coefficients, left) + _sorted_averages(coefficients, right))
    return c[0].reshape(shape), c[1].reshape(shape), c[2].reshape(shape)


def _sorted_averages(coefficients: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted averages ``(3, batch)`` of per-evaluation coefficients ``(rules, batch, 3)``."""
    return (np.sum(weights[..., None] * coefficients, axis=0) / np.sum(weights, axis=0)[:, None]).T


def decomposition(system: T1FLC | IT2FLC | JointController, x1: Any, x2: Any
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(C1, C2, C0)`` of a fuzzy system (or a joint controller's) at ``(x1, x2)``.

    Parameters
    ----------
    system : T1FLC, IT2FLC or JointController
        The system; for a joint controller, its fuzzy system (the inputs are the
        normalised ones, not the errors).
    x1, x2 : array_like
        Normalised inputs, clipped to [-1, 1].
    """
    if isinstance(system, JointController):
        system = system.flc
    if isinstance(system, T1FLC):
        return t1_decomposition(system.to_vector(), x1, x2, system.rules)
    if isinstance(system, IT2FLC):
        return it2_decomposition(system.to_vector(), x1, x2, system.rules,
                                 system.type_reduction)
    raise ValueError(
        f"system = {system!r}: give a T1FLC, an IT2FLC or a JointController"
    )


@dataclasses.dataclass(frozen=True)
class ConditionCheck:
    """Where one sufficient condition fails on the grid.

    Attributes
    ----------
    name : str
        The condition, e.g. ``"C1 > 0"``.
    source : str
        Where it comes from in the paper.
    points : int
        Grid points it was evaluated on.
    failures : int
        Points where it fails.
    worst_x : (float, float)
        The input ``(x1, x2)`` with the smallest margin.
    worst_margin : float
        That margin (condition value minus its bound; negative means failing).
    """

    name: str
    source: str
    points: int
    failures: int
    worst_x: tuple[float, float]
    worst_margin: float

    @property
    def fail_fraction(self) -> float:
        """Fraction of the evaluated points where the condition fails."""
        return self.failures / self.points

    @property
    def holds(self) -> bool:
        """True if the condition holds on every evaluated point."""
        return self.failures == 0

    def to_dict(self) -> dict[str, Any]:
        """Return the check as a JSON-ready dict."""
        return {"name": self.name, "source": self.source, "points": self.points,
                "failures": self.failures, "fail_fraction": self.fail_fraction,
                "worst_x": list(self.worst_x), "worst_margin": self.worst_margin}


@dataclasses.dataclass(frozen=True)
class JointStability:
    """Section 6's conditions for one joint controller on a grid of the input square.

    Attributes
    ----------
    joint : int or None
        1 or 2 within a two-joint controller, None for a lone joint controller.
    grid : int
        Points per axis of the grid on [-1, 1]^2.
    conditions : tuple of ConditionCheck
        ``C1 > 0``, ``C2 > 0``, ``x1*C0 > 0`` and eq. 45.
    k0 : float
        The controller's output scaling, V.
    voltage_limit : float
        ``u_max``, V.
    c0_max : float
        Largest ``|C0|`` on the grid.
    k0_eq48 : float
        ``u_max / c0_max``, the value eq. 48 prescribes for ``k0``, V.
    """

    joint: int | None
    grid: int
    conditions: tuple[ConditionCheck, ...]
    k0: float
    voltage_limit: float
    c0_max: float
    k0_eq48: float

    @property
    def satisfied(self) -> bool:
        """True if every grid condition holds (eq. 48's equality is reported, not required)."""
        return all(check.holds for check in self.conditions)

    @property
    def k0_ratio(self) -> float:
        """``k0 / k0_eq48``: 1 where the controller follows eq. 48."""
        return self.k0 / self.k0_eq48

    def condition(self, name: str) -> ConditionCheck:
        """Return the check called ``name`` (``KeyError`` if there is none)."""
        for check in self.conditions:
            if check.name == name:
                return check
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """Return the report as a JSON-ready dict."""
        return {"joint": self.joint, "grid": self.grid, "satisfied": self.satisfied,
                "k0": self.k0, "voltage_limit": self.voltage_limit, "c0_max": self.c0_max,
                "k0_eq48": self.k0_eq48, "k0_ratio": self.k0_ratio,
                "conditions": [check.to_dict() for check in self.conditions]}


@dataclasses.dataclass(frozen=True)
class StabilityReport:
    """Section 6's conditions for every joint of a controller."""

    joints: tuple[JointStability, ...]

    @property
    def satisfied(self) -> bool:
        """True if every joint satisfies every grid condition."""
        return all(joint.satisfied for joint in self.joints)

    def to_dict(self) -> dict[str, Any]:
        """Return the report as a JSON-ready dict."""
        return {"satisfied": self.satisfied,
                "joints": [joint.to_dict() for joint in self.joints]}

    def summary(self) -> tuple[str, ...]:
        """Return readable lines, one per joint and condition."""
        lines = []
        for joint in self.joints:
            label = f"joint {joint.joint}" if joint.joint is not None else "joint"
            lines.append(f"{label}: k0 = {joint.k0:g} V, eq. 48 gives u_max/c0_max = "
                         f"{joint.k0_eq48:g} V (ratio {joint.k0_ratio:.3g})")
            for check in joint.conditions:
                x1, x2 = check.worst_x
                lines.append(f"  {check.name:<28} fails on {100 * check.fail_fraction:5.1f} % "
                             f"of {check.points} points; worst margin {check.worst_margin:.3g} "
                             f"at x = ({x1:.3g}, {x2:.3g})")
        return tuple(lines)


def _check(name: str, source: str, margin: np.ndarray, fails: np.ndarray,
           x1: np.ndarray, x2: np.ndarray) -> ConditionCheck:
    worst = int(np.argmin(margin))
    return ConditionCheck(name, source, int(margin.size), int(np.count_nonzero(fails)),
                          (float(x1[worst]), float(x2[worst])), float(margin[worst]))


def _joint_stability(joint: JointController, grid: int, voltage_limit: float,
                     number: int | None) -> JointStability:
    axis = np.linspace(-1.0, 1.0, grid)
    x1, x2 = (a.ravel() for a in np.meshgrid(axis, axis, indexing="ij"))
    c1, c2, c0 = decomposition(joint, x1, x2)
    off_axis = x1 != 0.0
    x1_off, x2_off = x1[off_axis], x2[off_axis]
    sign_margin = x1_off * c0[off_axis]
    bound_margin = joint.k0 * sign_margin - np.abs(x1_off) * voltage_limit
    checks = (
        _check("C1 > 0", "eq. 28, 42", c1, c1 <= 0.0, x1, x2),
        _check("C2 > 0", "eq. 29, 38", c2, c2 <= 0.0, x1, x2),
        _check("x1*C0 > 0", "eq. 30, 45", sign_margin, sign_margin <= 0.0, x1_off, x2_off),
        _check("k0*C0*x1 >= |x1|*u_max", "eq. 45", bound_margin, bound_margin < 0.0,
               x1_off, x2_off),
    )
    c0_max = float(np.max(np.abs(c0)))
    k0_eq48 = voltage_limit / c0_max if c0_max > 0.0 else math.inf
    return JointStability(number, grid, checks, joint.k0, voltage_limit, c0_max, k0_eq48)


def check_stability(controller: FuzzyController | JointController, grid: int = 101, *,
                    voltage_limit: float | None = None) -> StabilityReport:
    """Return where section 6's sufficient conditions fail on a grid of the input square.

    Parameters
    ----------
    controller : FuzzyController or JointController
        The controller to check (both joints of a two-joint controller).
    grid : int
        Points per axis on [-1, 1]^2 (>= 2); the default includes x = 0 and the
        corners.
    voltage_limit : float, optional
        ``u_max``, V; by default the controller's (40 V for a joint controller).

    Returns
    -------
    StabilityReport
    """
    if isinstance(grid, bool) or not isinstance(grid, numbers.Integral) or grid < 2:
        raise ValueError(f"grid = {grid!r}: give the number of points per axis, an integer >= 2")
    if isinstance(controller, FuzzyController):
        limit = controller.voltage_limit if voltage_limit is None else voltage_limit
        joints = tuple(_joint_stability(j, int(grid), float(limit), n)
                       for n, j in enumerate(controller.joints, start=1))
    elif isinstance(controller, JointController):
        limit = PAPER_PLANT.voltage_limit if voltage_limit is None else voltage_limit
        joints = (_joint_stability(controller, int(grid), float(limit), None),)
    else:
        raise ValueError(
            f"controller = {controller!r}: give a FuzzyController or a JointController"
        )
    if not (isinstance(limit, numbers.Real) and limit > 0.0):
        raise ValueError(f"voltage_limit = {limit!r}: must be > 0 V")
    return StabilityReport(joints)
