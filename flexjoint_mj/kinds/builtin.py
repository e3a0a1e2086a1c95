"""The package's own controller kinds, defined through the kind interface like a plug-in.

``"t1"`` and ``"it2"``: the paper's fuzzy controllers
(:class:`flexjoint_mj.fuzzy.FuzzyController`), searched in
:class:`flexjoint_mj.fuzzy.search.FuzzySearchSpace`; options ``rules`` (the rule
base, the paper's nine by default) and, for IT2, ``type_reduction``.

``"pd"``: the linear baseline (:class:`flexjoint_mj.baselines.PDController`),
searched log-uniformly in a :class:`flexjoint_mj.search_space.ParameterBox`
(``kp`` 0.1 to 1000 V/rad, ``kd`` 0.01 to 100 V·s/rad: a link-side PD is stable for
roughly Kp 5–60 V/rad and Kd up to 3–10 V·s/rad, and the box holds that band with a
decade or more on either side); options ``gravity_compensation`` and ``model``: the
controller's model (:func:`flexjoint_mj.kinds.files.controller_model`, a parameter
file's ``"model"``), which its gravity compensation believes in as its feed-forward
does; a batch fills the option from its own ``model``, so the two are one setting.

The registry registers :data:`BUILTIN_KINDS` on first use. Importing this module
compiles nothing (the twin's compiled laws load on first use).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from flexjoint_mj.baselines import PDController, gravity_voltage, pd_voltages
from flexjoint_mj.fuzzy.controller import FuzzyController
from flexjoint_mj.fuzzy.inference import it2_output, t1_output
from flexjoint_mj.fuzzy.membership import check_vector, value_names, vector_size
from flexjoint_mj.fuzzy.rules import PAPER_RULES, RuleBase
from flexjoint_mj.fuzzy.search import FuzzySearchSpace
from flexjoint_mj.fuzzy.type_reduction import INTERVAL_REDUCERS, check_type_reduction
from flexjoint_mj.kinds.base import ControllerKind, TwinLaw
from flexjoint_mj.lqr import LQR_WEIGHT_NAMES, LQRController, check_lqr_vectors
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant
from flexjoint_mj.search_space import Coordinate, ParameterBox

__all__ = ["T1", "IT2", "PD", "LQR", "BUILTIN_KINDS"]

_SCALING = ("k1", "k2", "k0")


# --- fuzzy kinds --------------------------------------------------------------------

def _check_rules(rules: Any) -> RuleBase:
    if not isinstance(rules, RuleBase):
        raise ValueError(f"rules is a {type(rules).__name__}: give a RuleBase")
    return rules


def _fuzzy_check_vectors(kind: str):
    mf_size = vector_size(kind)

    def check(rows: np.ndarray) -> None:
        blocks = rows.reshape(-1, 2, mf_size + 3)
        gains = blocks[:, :, mf_size:]
        if np.any(gains <= 0.0):
            b, joint, i = (int(v) for v in np.argwhere(gains <= 0.0)[0])
            raise ValueError(
                f"controller {b}: joint {joint + 1} {_SCALING[i]} = "
                f"{float(gains[b, joint, i])!r} must be > 0 (eq. 31, 23 scaling factors)"
            )
        mf = blocks[:, :, :mf_size]
        for bad in np.flatnonzero(~_membership_ok(kind, mf)):
            for joint in range(2):
                # The fuzzy package's own check words the message.
                check_vector(mf[bad, joint], kind,
                             where=f"controller {bad}: joint {joint + 1} mf")
            raise ValueError(f"controller {b}: invalid membership parameters")

    return check


def _membership_ok(kind: str, mf: np.ndarray) -> np.ndarray:
    """Vectorised form of ``check_vector``'s rules, per controller ``(B,)``."""
    per_set = vector_size(kind) // 6
    sets = mf.reshape(mf.shape[0], 2, 2, 3, per_set)  # (B, joint, input, set, values)
    widths_ok = np.all(sets[..., 1:] > 0.0, axis=(1, 2, 3, 4))
    ordered = np.all(np.diff(sets[..., 0], axis=-1) >= 0.0, axis=(1, 2, 3))
    ok = widths_ok & ordered
    if per_set == 3:
        ok &= np.all(sets[..., 1] <= sets[..., 2], axis=(1, 2, 3))
    return ok


def _fuzzy_numpy_law(output, size: int):
    def law(rows, z1, z2, u_kind, limit, period_s, state):
        mf = rows[:, :, :size]
        k1, k2, k0 = rows[:, :, size], rows[:, :, size + 1], rows[:, :, size + 2]
        # eq. (31); the fuzzy core clips the scaled inputs to [-1, 1] itself; eq. (23).
        return np.clip(k0 * output(mf, k1 * z1, k2 * z2), -limit, limit)

    return law


def _t1_twin_law(*, rules: RuleBase) -> TwinLaw:
    from flexjoint_mj.fuzzy.laws import STATE_SIZE, t1_law

    return TwinLaw(
        numpy=_fuzzy_numpy_law(lambda mf, x1, x2: t1_output(mf, x1, x2, rules),
                               vector_size("t1")),
        compiled=t1_law, ints=rules.antecedent_array, floats=rules.consequent_array,
        state_size=STATE_SIZE, work_shape=(3, len(rules)))


def _it2_twin_law(*, type_reduction: str, rules: RuleBase) -> TwinLaw:
    from flexjoint_mj.fuzzy.compiled import method_code
    from flexjoint_mj.fuzzy.laws import STATE_SIZE, it2_law

    return TwinLaw(
        numpy=_fuzzy_numpy_law(
            lambda mf, x1, x2: it2_output(mf, x1, x2, rules, type_reduction),
            vector_size("it2")),
        compiled=it2_law, mode=method_code(type_reduction), ints=rules.antecedent_array,
        floats=rules.consequent_array, state_size=STATE_SIZE, work_shape=(3, len(rules)))


def _t1_options(*, rules: RuleBase) -> dict[str, Any]:
    return {"rules": _check_rules(rules)}


def _it2_options(*, type_reduction: str, rules: RuleBase) -> dict[str, Any]:
    check_type_reduction(type_reduction)
    return {"type_reduction": type_reduction, "rules": _check_rules(rules)}


def _it2_swarm_options(*, type_reduction: str, rules: RuleBase) -> dict[str, Any]:
    # KM, EKM, EIASC and the exact enumeration give the same interval (they stop on the
    # same switch point, flexjoint_mj.fuzzy.type_reduction), and the exact one needs no
    # iteration: measured on the twin, a stable IT2 loop costs about a third less with
    # it than with KM. Nie-Tan is not an interval reducer and is used as it is.
    fast = "exact" if type_reduction in INTERVAL_REDUCERS else type_reduction
    return {"type_reduction": fast, "rules": rules}


def _plot_membership(controller: FuzzyController, path: str | os.PathLike[str]) -> None:
    from flexjoint_mj.fuzzy.plots import plot_membership

    plot_membership(controller, path)


def _describe_fuzzy(controller: FuzzyController) -> dict[str, Any]:
    return {f"j{j + 1}.{name}": getattr(joint, name)
            for j, joint in enumerate(controller.joints) for name in _SCALING}


def _fuzzy_kind(kind: str, description: str, twin_law, options, check_options,
                swarm_options=None) -> ControllerKind:
    return ControllerKind(
        name=kind,
        description=description,
        per_joint_names=tuple(value_names(kind)) + _SCALING,
        from_vector=lambda vector, **settings: FuzzyController.from_vector(kind, vector,
                                                                           **settings),
        from_dict=FuzzyController.from_dict,
        search_space=lambda **ranges: FuzzySearchSpace(kind, **ranges),
        twin_law=twin_law,
        check_vectors=_fuzzy_check_vectors(kind),
        options=options,
        check_options=check_options,
        describe=_describe_fuzzy,
        plot_parameters=_plot_membership,
        swarm_options=swarm_options,
    )


T1 = (_fuzzy_kind(
    "t1", "type-1 fuzzy controller of the paper (sections 3, 5): 9 rules, Gaussian sets",
    _t1_twin_law, {"rules": PAPER_RULES}, _t1_options))

IT2 = (_fuzzy_kind(
    "it2", "interval type-2 fuzzy controller of the paper (sections 3, 5): uncertain "
           "widths, centre-of-sets type reduction",
    _it2_twin_law, {"type_reduction": "km", "rules": PAPER_RULES}, _it2_options,
    _it2_swarm_options))


# --- PD baseline -------------------------------------------------------------------

_PD_BOX = ParameterBox("pd", (Coordinate("kp", 0.1, 1e3), Coordinate("kd", 1e-2, 1e2)))


def _pd_check_vectors(rows: np.ndarray) -> None:
    negative = rows < 0.0
    if np.any(negative):
        b, i = (int(v) for v in np.argwhere(negative)[0])
        name = ("kp", "kd")[i % 2]
        raise ValueError(
            f"controller {b}: joint {i // 2 + 1} {name} = {float(rows[b, i])!r} must be >= 0"
        )


def _pd_numpy_law(rows, z1, z2, u_kind, limit, period_s, state):
    return pd_voltages(rows, z1, z2, u_kind, limit)


def _pd_twin_law(*, gravity_compensation: bool, model: PlantParams) -> TwinLaw:
    from flexjoint_mj.baseline_laws import pd_law

    def gravity(q_ref, dq_ref):
        return gravity_voltage(q_ref, model)

    return TwinLaw(numpy=_pd_numpy_law, compiled=pd_law,
                   kind_input=gravity if gravity_compensation else None)


def _pd_options(*, gravity_compensation: bool, model: PlantParams) -> dict[str, Any]:
    return {"gravity_compensation": bool(gravity_compensation), "model": check_plant(model)}


def _describe_pd(controller: PDController) -> dict[str, Any]:
    return {f"j{j + 1}.{name}": getattr(joint, name)
            for j, joint in enumerate(controller.joints) for name in ("kp", "kd")}


PD = (ControllerKind(
    name="pd",
    description="PD voltage controller on the link angles, optionally with gravity "
                "compensation (the linear baseline)",
    per_joint_names=("kp", "kd"),
    from_vector=PDController.from_vector,
    from_dict=PDController.from_dict,
    search_space=_PD_BOX.with_ranges,
    twin_law=_pd_twin_law,
    check_vectors=_pd_check_vectors,
    options={"gravity_compensation": False, "model": PAPER_PLANT},
    check_options=_pd_options,
    describe=_describe_pd,
))

# --- LQR baseline -------------------------------------------------------------------

# Per joint, log-uniformly: the link-angle weight from 1e2 to 1e9 V²/rad² (an error of
# 0.1 rad to 30 µrad worth 1 V), the speed weight from 1e-3 to 1e5 V²s²/rad², the integral
# weight from 1e2 to 1e11 V²/(rad·s)².
_LQR_BOX = ParameterBox("lqr", (Coordinate("angle", 1e2, 1e9), Coordinate("speed", 1e-3, 1e5),
                                Coordinate("integral", 1e2, 1e11)))


def _lqr_numpy_law(rows, z1, z2, u_kind, limit, period_s, state):
    # The kind's own law adds nothing: its feedback is the observer's.
    return np.zeros(np.shape(z1))


def _lqr_twin_law() -> TwinLaw:
    from flexjoint_mj.baseline_laws import zero_law

    return TwinLaw(numpy=_lqr_numpy_law, compiled=zero_law)


def _lqr_feedback(rows: np.ndarray, model: PlantParams, period_s: float,
                  observer: Any) -> np.ndarray:
    from flexjoint_mj.observer import lqr_feedback_rows

    weights = np.ones((rows.shape[0], 2, 4))  # the effort weights stay 1 /V²
    weights[:, :, 0:3] = rows.reshape(-1, 2, 3)
    return lqr_feedback_rows(model, period_s, weights.reshape(-1, 8),
                             observer.operating_point_rad)


def _describe_lqr(controller: LQRController) -> dict[str, Any]:
    vector = controller.to_vector()
    return {f"j{j + 1}.{name}": float(vector[3 * j + i])
            for j in range(2) for i, name in enumerate(LQR_WEIGHT_NAMES)}


LQR = ControllerKind(
    name="lqr",
    description="LQR state feedback with integral action on a Kalman observer of the state "
                "and of voltage and link-torque disturbances (the state-feedback baseline)",
    per_joint_names=LQR_WEIGHT_NAMES,
    from_vector=LQRController.from_vector,
    from_dict=LQRController.from_dict,
    search_space=_LQR_BOX.with_ranges,
    twin_law=_lqr_twin_law,
    check_vectors=check_lqr_vectors,
    describe=_describe_lqr,
    observer_feedback=_lqr_feedback,
)

BUILTIN_KINDS = (T1, IT2, PD, LQR)
"""The package's own kinds, in the order commands list them."""
