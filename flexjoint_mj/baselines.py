"""Linear baselines the paper lacks: a per-joint PD on the link angles.

Each motor voltage is

    u_i = kp_i * z1_i + kd_i * z2_i + u_g,i,     z1 = q_ref - q,  z2 = dq_ref - dq,

saturated to ±voltage_limit, the same inputs (eq. 32–33) and the same limit as the
fuzzy controllers. With gravity compensation, ``u_g`` is the static voltage that
holds the arm at ``q_ref``: at rest the link balances the spring,
``K (r qm - q) = g(q)``, the rotor balances the spring through the gear,
``r K (r qm - q) = Km I``, so ``I = r g(q) / Km`` and ``u = R I``. It is computed
from the controller's own model of the plant (``model``, the paper's by default),
not from the plant being controlled: under parameter error it is off like a real
feed-forward would be.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint_mj.dynamics import gravity_vector
from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant

__all__ = ["PDGains", "PDController", "gravity_voltage", "pd_voltages"]


def gravity_voltage(q_ref, model: PlantParams = PAPER_PLANT) -> np.ndarray:
    """Return the motor voltages that hold the links at rest at ``q_ref``, V.

    Parameters
    ----------
    q_ref : array_like, shape (..., 2)
        Link angles, rad.
    model : PlantParams
        PlantParams
        The plant constants the compensation believes in.

    Returns
    -------
    ndarray, shape (..., 2)
        ``R * r * g(q_ref) / Km`` per joint (see the module docstring).
    """
    factor = np.asarray(model.R) * np.asarray(model.r) / np.asarray(model.Km)
    return factor * gravity_vector(q_ref, model)


@dataclasses.dataclass(frozen=True)
class PDGains:
    """Gains of one joint's PD law.

    Attributes
    ----------
    kp : float
        Proportional gain, V/rad (>= 0).
    kd : float
        Derivative gain, V·s/rad (>= 0).
    """

    kp: float
    kd: float

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} = {value!r}: a PD gain must be a number") from None
            if not (math.isfinite(number) and number >= 0.0):
                raise ValueError(f"{name} = {value!r}: a PD gain must be finite and >= 0")
            object.__setattr__(self, name, number)


@dataclasses.dataclass(frozen=True)
class PDController:
    """Two-joint PD voltage controller, optionally with gravity compensation.

    Called like the fuzzy controllers: ``controller(q_ref, dq_ref, q, dq) -> u``.

    Attributes
    ----------
    joints : tuple of PDGains
        The gains of joint 1 and joint 2.
    gravity_compensation : bool
        Add :func:`gravity_voltage` of ``q_ref``.
    voltage_limit : float
        Output saturation, V (section 7: ±40 V).
    model : PlantParams
        The plant this controller believes in: the constants of its gravity
        compensation and, wherever it runs, of its feed-forward, planned start and
        observer (:func:`flexjoint_mj.kinds.files.controller_model`); the paper's by
        default, never the simulated plant's.
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        Reference feed-forward added to this controller's voltage wherever it runs
        (:mod:`flexjoint_mj.feedforward`).
    integral_gain : (float, float)
        Integral gains of joint 1 and joint 2, V/(rad·s), applied by every closed loop
        after this law (:mod:`flexjoint_mj.integral`); default none, ``(0, 0)``.
    observer : ObserverSettings or None
        Observer-based feedback (:mod:`flexjoint_mj.observer`): the law acts on the
        observed error from the planned state and the estimated disturbances are
        cancelled; default None, none (the parameter file's ``"observer"``).
    """

    joints: tuple[PDGains, PDGains]
    gravity_compensation: bool = False
    voltage_limit: float = PAPER_PLANT.voltage_limit
    model: PlantParams = PAPER_PLANT
    feedforward: str = "none"
    integral_gain: tuple[float, float] = NO_INTEGRAL
    observer: Any = None
    # ((kp, kd), (kp, kd)) as one array for pd_voltages, made by __post_init__.
    _gains: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    kind = "pd"

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if len(joints) != 2 or not all(isinstance(j, PDGains) for j in joints):
            raise ValueError("PDController needs joints=(PDGains, PDGains), one per joint")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "feedforward", check_feedforward(self.feedforward))
        object.__setattr__(self, "integral_gain", check_integral_gain(self.integral_gain))
        check_plant(self.model)
        if not (math.isfinite(self.voltage_limit) and self.voltage_limit > 0.0):
            raise ValueError(f"voltage_limit = {self.voltage_limit!r}: must be > 0")
        object.__setattr__(self, "_gains", np.array([[j.kp, j.kd] for j in joints]))

    def __call__(self, q_ref, dq_ref, q, dq) -> np.ndarray:
        """Return the motor voltages ``(..., 2)``, V, for references and link states.

        Parameters
        ----------
        q_ref, dq_ref : array_like, shape (..., 2)
            Desired link angles (rad) and velocities (rad/s).
        q, dq : array_like, shape (..., 2)
            Measured link angles (rad) and velocities (rad/s).
        """
        q_ref = np.asarray(q_ref, dtype=float)
        u_g = gravity_voltage(q_ref, self.model) if self.gravity_compensation else 0.0
        return pd_voltages(self._gains, q_ref - q, np.asarray(dq_ref, float) - dq, u_g,
                           self.voltage_limit)

    def options(self) -> dict[str, Any]:
        """Return the settings the swarm does not tune: the gravity compensation and its model."""
        return {"gravity_compensation": self.gravity_compensation, "model": self.model}

    def to_vector(self) -> np.ndarray:
        """Return ``[kp1, kd1, kp2, kd2]`` (V/rad, V·s/rad)."""
        return np.array([value for j in self.joints for value in (j.kp, j.kd)])

    @classmethod
    def from_vector(cls, vector, **options: Any) -> PDController:
        """Build from ``[kp1, kd1, kp2, kd2]``; ``options`` are the other fields."""
        values = np.asarray(vector, dtype=float).ravel()
        if values.size != 4:
            raise ValueError(
                f"a PD vector has 4 values [kp1, kd1, kp2, kd2], got {values.size}"
            )
        joints = (PDGains(values[0], values[1]), PDGains(values[2], values[3]))
        return cls(joints=joints, **options)

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form ``{"controller": "pd", ...}``."""
        return {
            "controller": "pd",
            "gravity_compensation": self.gravity_compensation,
            "joints": [{"kp": j.kp, "kd": j.kd} for j in self.joints],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PDController:
        """Build from the parameter-file form; ``ValueError`` names what is wrong."""
        if not isinstance(data, Mapping):
            raise ValueError("a PD parameter file must hold a JSON object")
        if data.get("controller") != "pd":
            raise ValueError(f"controller = {data.get('controller')!r}: expected 'pd'")
        unknown = sorted(set(data) - {"controller", "gravity_compensation", "joints"})
        if unknown:
            raise ValueError(f"unknown key(s) in a PD parameter file: {', '.join(unknown)}")
        compensation = data.get("gravity_compensation", False)
        if not isinstance(compensation, bool):
            raise ValueError(
                f"gravity_compensation = {compensation!r}: must be true or false"
            )
        joints = data.get("joints")
        if not isinstance(joints, list) or len(joints) != 2:
            raise ValueError("joints must be a list of two objects {\"kp\": .., \"kd\": ..}")
        gains = []
        for index, joint in enumerate(joints):
            if not isinstance(joint, Mapping) or set(joint) != {"kp", "kd"}:
                raise ValueError(f"joints[{index}] must be an object with exactly kp and kd")
            try:
                gains.append(PDGains(joint["kp"], joint["kd"]))
            except ValueError as error:
                raise ValueError(f"joints[{index}].{error}") from None
        first, second = gains
        return cls(joints=(first, second), gravity_compensation=compensation)


def pd_voltages(gains, z1, z2, u_kind, limit_v: float) -> np.ndarray:
    """Return ``clip(kp z1 + kd z2 + u_kind, ±limit_v)`` per joint, V.

    The one numpy form of the PD law: the per-step controller and the twin's numpy
    back end both call it (the twin's compiled kernel is its scalar twin).

    Parameters
    ----------
    gains : array_like, shape (..., 2, 2)
        ``[[kp1, kd1], [kp2, kd2]]`` per controller, V/rad and V·s/rad.
    z1, z2 : array_like, shape (..., 2)
        Angle errors (rad) and speed errors (rad/s).
    u_kind : array_like or float
        Voltage added before the clip (the gravity compensation), V.
    limit_v : float
        Voltage limit, V.
    """
    gains = np.asarray(gains, dtype=float)
    u = gains[..., 0] * z1 + gains[..., 1] * z2 + u_kind
    return np.clip(u, -limit_v, limit_v)
