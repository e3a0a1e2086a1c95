"""A batch of controllers of one kind, as the parameter matrix the twin runs.

Definition apart from evaluation: :class:`ControllerBatch` only describes B
controllers (their kind, their parameter vectors and the settings they share); the
twin evaluates them. Layouts, per joint and joint 1 first:

``"t1"``  ``[mf (12), k1, k2, k0]``, 15 values, 30 for both joints;
``"it2"`` ``[mf (18), k1, k2, k0]``, 21 values, 42 for both joints
          (``FuzzyController.to_vector()``, contract and section 5);
``"pd"``  ``[kp, kd]`` (V/rad, V·s/rad), 4 values for both joints.

The PD law is ``u = kp·z1 + kd·z2 + u_g`` with ``z1 = q_ref - q``, ``z2 = dq_ref -
dq``, then saturated; with gravity compensation ``u_g = R·r·g_i(q_ref) / Km``, the
static voltage that holds the arm at ``q_ref`` (at equilibrium the spring carries
gravity, ``K(r·qm - q) = g(q)``, and the rotor balances the spring,
``r·K(r·qm - q) = Km·I``, so ``I = r·g(q) / Km`` and ``u = R·I``), computed from
``model_params`` (the controller's model of the plant, not the simulated plant).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np

from flexjoint_mj.fuzzy.membership import check_vector
from flexjoint_mj.fuzzy.rules import PAPER_RULES, RuleBase
from flexjoint_mj.fuzzy.type_reduction import TYPE_REDUCERS
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.search_space import PER_JOINT_DIMS

__all__ = ["ControllerBatch", "CONTROLLER_KINDS", "MF_VALUES"]

CONTROLLER_KINDS = ("t1", "it2", "pd")
MF_VALUES = {"t1": 12, "it2": 18}  # membership values per joint (contract)


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerBatch:
    """B controllers of one kind, one parameter vector each.

    Parameters
    ----------
    kind : {"t1", "it2", "pd"}
        Controller kind.
    vectors : array_like, shape ``(..., dims)``
        One contract vector per controller (30 values T1, 42 IT2, 4 PD); any
        leading axes, which the twin's results keep. Stored as a read-only copy.
    type_reduction : str
        IT2 reducer, as ``IT2FLC``'s (default ``"km"``; ``"exact"`` gives the same
        numbers without iteration). Ignored for other kinds.
    gravity_compensation : bool
        PD only: add ``u_g = R·r·g_i(q_ref) / Km`` (see the module docstring).
    voltage_limit : float
        The controller's own saturation, V (default the paper's 40 V, section 7).
    rules : RuleBase, optional
        Fuzzy rule base; default the paper's nine rules (they stay fixed).
    model_params : PlantParams, optional
        The plant model behind the PD gravity compensation; default the paper's.

    Raises
    ------
    ValueError
        On an unknown kind or reducer, a wrong vector length, a non-finite value,
        an invalid membership block (non-positive width, ``sigma_lower >
        sigma_upper``, unordered means), a non-positive fuzzy scaling factor or a
        negative PD gain. The message names the controller and the value.
    """

    kind: str
    vectors: Any
    type_reduction: str = "km"
    gravity_compensation: bool = False
    voltage_limit: float = PAPER_PLANT.voltage_limit  # V, section 7
    rules: RuleBase | None = None
    model_params: PlantParams | None = None

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise ValueError(
                f"kind = {self.kind!r}: unknown controller kind; use one of "
                f"{', '.join(CONTROLLER_KINDS)}"
            )
        if self.type_reduction not in TYPE_REDUCERS:
            raise ValueError(
                f"type_reduction = {self.type_reduction!r}: unknown reducer; use one of "
                f"{', '.join(TYPE_REDUCERS)}"
            )
        if self.rules is None:
            object.__setattr__(self, "rules", PAPER_RULES)
        elif not isinstance(self.rules, RuleBase):
            raise ValueError(f"rules is a {type(self.rules).__name__}: give a RuleBase")
        if self.model_params is None:
            object.__setattr__(self, "model_params", PAPER_PLANT)
        elif not isinstance(self.model_params, PlantParams):
            raise ValueError(
                f"model_params is a {type(self.model_params).__name__}: give PlantParams"
            )
        limit = float(self.voltage_limit)
        if not (np.isfinite(limit) and limit > 0.0):
            raise ValueError(f"voltage_limit = {self.voltage_limit!r}: must be finite and > 0 V")
        object.__setattr__(self, "voltage_limit", limit)
        object.__setattr__(self, "gravity_compensation", bool(self.gravity_compensation))
        vectors = np.array(self.vectors, dtype=float)
        if vectors.ndim == 0 or vectors.shape[-1] != self.dims:
            raise ValueError(
                f"vectors have shape {vectors.shape}: the last axis must hold the "
                f"{self.dims} values of a {self.kind} controller"
            )
        if vectors.size == 0:
            raise ValueError("vectors hold no controller: give at least one row")
        self._validate(vectors.reshape(-1, self.dims))
        vectors.setflags(write=False)
        object.__setattr__(self, "vectors", vectors)

    @property
    def dims(self) -> int:
        """Length of one controller's vector (both joints)."""
        return 2 * PER_JOINT_DIMS[self.kind]

    @property
    def shape(self) -> tuple[int, ...]:
        """Leading shape of the batch (``vectors.shape[:-1]``)."""
        return self.vectors.shape[:-1]

    @property
    def size(self) -> int:
        """Number of controllers B."""
        return int(np.prod(self.shape, dtype=np.int64))

    def rows(self) -> np.ndarray:
        """Return the vectors as a C-contiguous ``(B, dims)`` float64 matrix."""
        return np.ascontiguousarray(self.vectors.reshape(self.size, self.dims))

    @classmethod
    def from_controllers(cls, controllers: Sequence[Any], **settings: Any) -> "ControllerBatch":
        """Return the batch of fuzzy controllers given as objects.

        Parameters
        ----------
        controllers : sequence of FuzzyController
            Controllers of one kind with ``kind`` and ``to_vector()`` (contract).
        **settings
            Further :class:`ControllerBatch` fields (``type_reduction``, ...).

        Returns
        -------
        ControllerBatch
            Shape ``(len(controllers),)``.
        """
        controllers = list(controllers)
        if not controllers:
            raise ValueError("controllers is empty: give at least one controller")
        kinds = {getattr(c, "kind", None) for c in controllers}
        if len(kinds) != 1:
            raise ValueError(
                f"controllers mix the kinds {sorted(map(str, kinds))}: a batch holds one kind"
            )
        vectors = np.stack([np.asarray(c.to_vector(), dtype=float) for c in controllers])
        return cls(kinds.pop(), vectors, **settings)

    def _validate(self, rows: np.ndarray) -> None:
        bad = ~np.isfinite(rows)
        if np.any(bad):
            b, i = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(f"controller {b}: vectors value {i} = {float(rows[b, i])!r} must be finite")
        if self.kind == "pd":
            negative = rows < 0.0
            if np.any(negative):
                b, i = (int(v) for v in np.argwhere(negative)[0])
                name = ("kp", "kd")[i % 2]
                raise ValueError(
                    f"controller {b}: joint {i // 2 + 1} {name} = {float(rows[b, i])!r} must be >= 0"
                )
            return
        per_joint = PER_JOINT_DIMS[self.kind]
        mf_size = MF_VALUES[self.kind]
        blocks = rows.reshape(-1, 2, per_joint)
        gains = blocks[:, :, mf_size:]
        if np.any(gains <= 0.0):
            b, joint, i = (int(v) for v in np.argwhere(gains <= 0.0)[0])
            raise ValueError(
                f"controller {b}: joint {joint + 1} {('k1', 'k2', 'k0')[i]} = "
                f"{float(gains[b, joint, i])!r} must be > 0 (eq. 31, 23 scaling factors)"
            )
        mf = blocks[:, :, :mf_size]
        for b in np.flatnonzero(~_membership_ok(self.kind, mf)):
            for joint in range(2):
                # The fuzzy package's own check words the message.
                check_vector(mf[b, joint], self.kind,
                             where=f"controller {b}: joint {joint + 1} mf")
            raise ValueError(f"controller {b}: invalid membership parameters")


def _membership_ok(kind: str, mf: np.ndarray) -> np.ndarray:
    """Vectorised form of ``check_vector``'s rules, per controller ``(B,)``."""
    per_set = 2 if kind == "t1" else 3
    sets = mf.reshape(mf.shape[0], 2, 2, 3, per_set)  # (B, joint, input, set, values)
    widths_ok = np.all(sets[..., 1:] > 0.0, axis=(1, 2, 3, 4))
    ordered = np.all(np.diff(sets[..., 0], axis=-1) >= 0.0, axis=(1, 2, 3))
    ok = widths_ok & ordered
    if kind == "it2":
        ok &= np.all(sets[..., 1] <= sets[..., 2], axis=(1, 2, 3))
    return ok
