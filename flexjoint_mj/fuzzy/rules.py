"""Rule bases of two-input TSK systems, and the paper's nine rules.

A rule reads ``if x1 is A and x2 is B then y = a1*x1 + a2*x2 + a0`` (eq. 11), where
A and B are labels of the three fuzzy sets of an input, numbered in the order of
the parameter vectors: 0 = N (negative), 1 = Z (zero), 2 = P (positive). A rule base
is plain data: one antecedent pair and one coefficient triple per rule, so a user
can pass another rule base of the same form to every system, function and kernel
of :mod:`flexjoint_mj.fuzzy`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["RuleBase", "PAPER_RULES", "SET_LABELS", "N", "Z", "P"]

SET_LABELS = ("N", "Z", "P")
N, Z, P = 0, 1, 2


@dataclasses.dataclass(frozen=True, repr=False)
class RuleBase:
    """First-order TSK rules over the three sets N, Z, P of two inputs.

    Parameters
    ----------
    antecedents : sequence of (int, int)
        Per rule, the set of input x1 and the set of input x2 that it fires on,
        each 0 (N), 1 (Z) or 2 (P).
    consequents : sequence of (float, float, float)
        Per rule, the coefficients ``(a1, a2, a0)`` of ``y = a1*x1 + a2*x2 + a0``
        (eq. 11); ``a1``, ``a2`` multiply the normalised inputs, so all three are
        dimensionless.

    Attributes
    ----------
    antecedent_array : ndarray of int64, shape ``(rules, 2)``
        Read-only array form of ``antecedents`` (what the kernels take).
    consequent_array : ndarray of float64, shape ``(rules, 3)``
        Read-only array form of ``consequents``; row i times ``[x1, x2, 1]`` is
        rule i's output.
    log_firing_map : ndarray of float64, shape ``(rules, 6)``
        Read-only matrix taking the six squared standardised distances
        ``((x - m) / sigma)**2`` (x1's N, Z, P, then x2's) to the rules' log firing
        strengths under the product t-norm: entries -1/2 where a rule uses a set.
    """

    antecedents: tuple[tuple[int, int], ...]
    consequents: tuple[tuple[float, float, float], ...]
    antecedent_array: np.ndarray = dataclasses.field(
        init=False, repr=False, compare=False)
    consequent_array: np.ndarray = dataclasses.field(
        init=False, repr=False, compare=False)
    log_firing_map: np.ndarray = dataclasses.field(
        init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        antecedents = _rows("antecedents", self.antecedents, 2)
        consequents = _rows("consequents", self.consequents, 3)
        if len(antecedents) != len(consequents):
            raise ValueError(
                f"RuleBase has {len(antecedents)} antecedents but {len(consequents)} "
                "consequents: give one of each per rule"
            )
        if not antecedents:
            raise ValueError("RuleBase has no rules: give at least one")
        labels = tuple(
            tuple(_label(f"antecedents[{i}][{j}]", value) for j, value in enumerate(row))
            for i, row in enumerate(antecedents)
        )
        coefficients = tuple(
            tuple(_coefficient(f"consequents[{i}][{j}]", value)
                  for j, value in enumerate(row))
            for i, row in enumerate(consequents)
        )
        object.__setattr__(self, "antecedents", labels)
        object.__setattr__(self, "consequents", coefficients)
        antecedent_array = np.array(labels, dtype=np.int64)
        consequent_array = np.array(coefficients, dtype=np.float64)
        # log(mu_a(x1) * mu_b(x2)) = -(d_a**2 + d_b**2) / 2 with d the standardised
        # distance (eq. 13-14 in log form); -1/2 is exact in binary, so a product with
        # this matrix adds the two terms and zeros, the same as adding them by hand.
        log_firing_map = np.zeros((len(labels), 6))
        rows = np.arange(len(labels))
        log_firing_map[rows, antecedent_array[:, 0]] = -0.5
        log_firing_map[rows, 3 + antecedent_array[:, 1]] = -0.5
        for array, name in ((antecedent_array, "antecedent_array"),
                            (consequent_array, "consequent_array"),
                            (log_firing_map, "log_firing_map")):
            array.flags.writeable = False
            object.__setattr__(self, name, array)

    def __repr__(self) -> str:
        if self == PAPER_RULES:
            return "PAPER_RULES"
        return f"RuleBase(antecedents={self.antecedents!r}, consequents={self.consequents!r})"

    def __len__(self) -> int:
        return len(self.antecedents)

    def describe(self) -> tuple[str, ...]:
        """Return one readable line per rule.

        For example ``"if x1 is Z and x2 is Z then y = 150*x1 + 10*x2"``.
        """
        lines = []
        for (first, second), (a1, a2, a0) in zip(self.antecedents, self.consequents, strict=True):
            terms = [f"{a:g}*{name}" for a, name in ((a1, "x1"), (a2, "x2")) if a != 0.0]
            if a0 != 0.0 or not terms:
                terms.append(f"{a0:g}")
            lines.append(
                f"if x1 is {SET_LABELS[first]} and x2 is {SET_LABELS[second]} "
                f"then y = {' + '.join(terms)}"
            )
        return tuple(lines)


def _rows(name: str, value: Any, width: int) -> tuple[tuple[Any, ...], ...]:
    try:
        rows = tuple(tuple(row) for row in value)
    except TypeError:
        raise ValueError(
            f"RuleBase.{name} = {value!r}: give a sequence of {width}-tuples, one per rule"
        ) from None
    for i, row in enumerate(rows):
        if len(row) != width:
            raise ValueError(
                f"RuleBase.{name}[{i}] = {row!r}: has {len(row)} values, needs {width}"
            )
    return rows


def _label(where: str, value: Any) -> int:
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
            or not 0 <= int(value) <= 2):
        raise ValueError(
            f"RuleBase.{where} = {value!r}: a set label must be 0 (N), 1 (Z) or 2 (P)"
        )
    return int(value)


def _coefficient(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"RuleBase.{where} = {value!r}: a coefficient must be a number")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"RuleBase.{where} = {value!r}: a coefficient must be finite")
    return number


def _paper_rules() -> RuleBase:
    # Section 6, rules 1-9: constants grow with x1 then x2 (cases 1-3 of the stability
    # design); only rule 5 (Z, Z) has a linear consequent, 150*x1 + 10*x2.
    table: Sequence[tuple[int, int, float, float, float]] = (
        (P, P, 0.0, 0.0, 1.0),     # rule 1
        (P, Z, 0.0, 0.0, 0.75),    # rule 2
        (P, N, 0.0, 0.0, 0.25),    # rule 3
        (Z, P, 0.0, 0.0, 0.5),     # rule 4
        (Z, Z, 150.0, 10.0, 0.0),  # rule 5
        (Z, N, 0.0, 0.0, -0.5),    # rule 6
        (N, P, 0.0, 0.0, -0.25),   # rule 7
        (N, Z, 0.0, 0.0, -0.75),   # rule 8
        (N, N, 0.0, 0.0, -1.0),    # rule 9
    )
    return RuleBase(
        antecedents=tuple((first, second) for first, second, *_ in table),
        consequents=tuple((c1, c2, c0) for _, _, c1, c2, c0 in table),
    )


PAPER_RULES = _paper_rules()
"""The nine rules of section 6 (product t-norm; rule i of the paper is row i - 1)."""
