"""The fuzzy controllers' joint laws for the compiled twin (:mod:`flexjoint_mj.twin.law`).

A joint's parameter row is its contract block ``[mf..., k1, k2, k0]``; ``ints`` and
``floats`` are the rule base's antecedent labels and consequent coefficients
(``RuleBase.antecedent_array``, ``RuleBase.consequent_array``); ``mode`` is the IT2
reducer code (:data:`flexjoint_mj.fuzzy.compiled.METHOD_CODES`); ``work`` is the
``(3, rules)`` scratch of :func:`flexjoint_mj.fuzzy.compiled.work_buffer`; ``state`` is the
joint's memo of its last output (:data:`STATE_SIZE` floats). The laws are
the fuzzy package's own kernel (eq. 31 scaling and clipping, inference, eq. 23), so
the twin and the per-step controller compute the same numbers. Compiled on first use.
"""

from __future__ import annotations

from numba import njit

from flexjoint_mj import _kernel_cache
from flexjoint_mj.fuzzy.compiled import MEMO_SIZE, joint_voltage_memo

__all__ = ["t1_law", "it2_law", "STATE_SIZE"]

STATE_SIZE = MEMO_SIZE
"""Joint state of both laws: the memo of :func:`~flexjoint_mj.fuzzy.compiled.joint_voltage_memo`."""


@njit(cache=True, error_model="numpy")
def t1_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    """Type-1 joint controller: ``clip(k0 * y(clip(k1*z1), clip(k2*z2)))``, V."""
    size = row.shape[0]
    return joint_voltage_memo(False, row[:size - 3], row[size - 3], row[size - 2],
                              row[size - 1], limit, z1, z2, ints, floats, mode, work, state)


@njit(cache=True, error_model="numpy")
def it2_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    """Interval type-2 joint controller with the reducer ``mode``, V."""
    size = row.shape[0]
    return joint_voltage_memo(True, row[:size - 3], row[size - 3], row[size - 2],
                              row[size - 1], limit, z1, z2, ints, floats, mode, work, state)


_kernel_cache.drop_stale((t1_law, it2_law),
                         ("flexjoint_mj.fuzzy.compiled", "flexjoint_mj.fuzzy.inference"),
                         "fuzzy_laws.dependencies.sha256")
