"""The state-feedback baseline: LQR with integral action on a Kalman observer.

:class:`LQRController` is the ``"lqr"`` kind's controller. All of its feedback is the
loop's observer-based feedback (:mod:`flexjoint_mj.observer`): the controller holds the
LQR cost's weights and the observer's settings, and gives the loop the gains of its
own model (:meth:`LQRController.observer_feedback`, the discrete Riccati solution of
:func:`flexjoint_mj.observer.lqr_feedback`); its per-joint law adds nothing. Its
feed-forward is set as every kind's is (none unless the file or the caller says; the
shipped tunings play the flatness feed-forward with a planned start).

Its vector is, per joint, the cost's weights on the link-angle error (V²/rad²), its speed
(V²·s²/rad²) and its integral (V²/(rad·s)²), against a weight of 1 /V² on the feedback
voltage: ``[angle1, speed1, integral1, angle2, speed2, integral2]``.

Parameter file::

    {"controller": "lqr",
     "joints": [{"angle": 1e5, "speed": 10.0, "integral": 1e7}, {...}],
     "feedforward": "flatness", "feedforward_start": "planned",
     "observer": {"link_noise_rad": 3e-5, ...}}

``"observer"`` (every kind's key, :mod:`flexjoint_mj.kinds.files`) may be left out: the
default :class:`~flexjoint_mj.observer.ObserverSettings`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain
from flexjoint_mj.observer import FeedbackGains, LQRWeights, ObserverSettings, lqr_feedback
from flexjoint_mj.params import PAPER_PLANT, PlantParams

__all__ = ["LQRController", "LQR_WEIGHT_NAMES", "check_lqr_vectors"]

LQR_WEIGHT_NAMES = ("angle", "speed", "integral")
"""The names of one joint's weights in the vector and the file."""

_ZERO = np.zeros(2)
_ZERO.setflags(write=False)


@functools.lru_cache(maxsize=256)
def _gains(model: PlantParams, period_s: float, weights: LQRWeights,
           operating_point_rad: tuple[float, float]) -> FeedbackGains:
    return lqr_feedback(model, period_s, weights, operating_point_rad)


@dataclasses.dataclass(frozen=True)
class LQRController:
    """LQR state feedback with integral action, acting on the loop's observer.

    Attributes
    ----------
    weights : LQRWeights
        The cost's weights (the effort weight stays 1 /V²).
    observer : ObserverSettings
        The observer's design assumptions (always on for this kind).
    voltage_limit : float
        Output saturation, V (section 7: ±40 V).
    feedforward : str
        The reference feed-forward (default ``"none"``, as every kind's).
    integral_gain : (float, float)
        The loop's own integral action after the law (none by default; this kind's
        integral is the LQR's).
    model : PlantParams
        The plant this controller believes in: its feed-forward's, planned start's,
        observer's and LQR design's (:func:`flexjoint_mj.kinds.files.controller_model`);
        default the paper's.
    """

    weights: LQRWeights
    observer: ObserverSettings = ObserverSettings()
    voltage_limit: float = PAPER_PLANT.voltage_limit
    feedforward: str = "none"
    integral_gain: tuple[float, float] = NO_INTEGRAL
    model: PlantParams = PAPER_PLANT

    kind = "lqr"

    def __post_init__(self) -> None:
        if not isinstance(self.weights, LQRWeights):
            raise ValueError(f"weights is a {type(self.weights).__name__}: give LQRWeights")
        if not isinstance(self.observer, ObserverSettings):
            raise ValueError("the LQR kind needs its observer: give ObserverSettings")
        limit = self.voltage_limit
        if not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
            raise ValueError(f"voltage_limit = {limit!r}: must be a positive number of volts")
        object.__setattr__(self, "voltage_limit", float(limit))
        object.__setattr__(self, "feedforward", check_feedforward(self.feedforward))
        object.__setattr__(self, "integral_gain", check_integral_gain(self.integral_gain))

    def __call__(self, q_ref, dq_ref, q, dq) -> np.ndarray:
        """Return the law's own voltage: none (the feedback is the observer's), V."""
        return _ZERO.copy()

    def observer_feedback(self, model: PlantParams, period_s: float) -> FeedbackGains:
        """Return the LQR gains of ``model`` (the controller's model) at ``period_s``."""
        return _gains(model, float(period_s), self.weights, self.observer.operating_point_rad)

    def options(self) -> dict[str, Any]:
        """Return the settings :meth:`from_vector` takes besides the vector."""
        return {}

    def to_vector(self) -> np.ndarray:
        """Return ``[angle1, speed1, integral1, angle2, speed2, integral2]``."""
        w = self.weights
        return np.array([w.angle[0], w.speed[0], w.integral[0],
                         w.angle[1], w.speed[1], w.integral[1]])

    @classmethod
    def from_vector(cls, vector, **settings: Any) -> LQRController:
        """Build from the vector; ``settings`` are the other fields."""
        values = np.asarray(vector, dtype=float).ravel()
        if values.size != 6:
            names = ", ".join(LQR_WEIGHT_NAMES)
            raise ValueError(f"an LQR vector has 6 values (per joint {names}), got {values.size}")
        weights = LQRWeights(angle=(values[0], values[3]), speed=(values[1], values[4]),
                             integral=(values[2], values[5]))
        return cls(weights=weights, **settings)

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form (the feed-forward and observer keys are the file
        layer's)."""
        w = self.weights
        data: dict[str, Any] = {
            "controller": "lqr",
            "joints": [{"angle": w.angle[j], "speed": w.speed[j], "integral": w.integral[j]}
                       for j in range(2)],
        }
        if self.voltage_limit != PAPER_PLANT.voltage_limit:
            data["voltage_limit"] = self.voltage_limit
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LQRController:
        """Build from the parameter-file form; ``ValueError`` names what is wrong."""
        unknown = sorted(set(data) - {"controller", "joints", "voltage_limit"})
        if unknown:
            raise ValueError(f"unknown key(s) in an LQR parameter file: {', '.join(unknown)}")
        joints = data.get("joints")
        if not isinstance(joints, list) or len(joints) != 2:
            raise ValueError('joints must be a list of two objects {"angle": .., "speed": .., '
                             '"integral": ..}')
        values = []
        for index, joint in enumerate(joints):
            if not isinstance(joint, Mapping) or set(joint) != set(LQR_WEIGHT_NAMES):
                raise ValueError(f"joints[{index}] must be an object with exactly "
                                 f"{', '.join(LQR_WEIGHT_NAMES)}")
            for name in LQR_WEIGHT_NAMES:
                value = joint[name]
                if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                        and math.isfinite(value) and value > 0):
                    raise ValueError(f"joints[{index}].{name} = {value!r}: must be a "
                                     "positive number")
                values.append(float(value))
        limit = data.get("voltage_limit", PAPER_PLANT.voltage_limit)
        # The file layer sets the feed-forward from the file's keys; absent keys mean none.
        return cls.from_vector(values, voltage_limit=limit, feedforward="none")

    def with_settings(self, **changes: Any) -> LQRController:
        """Return a copy with fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def check_lqr_vectors(rows: np.ndarray) -> None:
    """Refuse vectors with a weight that is not positive, naming the controller and entry.

    Raises
    ------
    ValueError
        On the first such entry.
    """
    bad = ~(rows > 0.0)
    if np.any(bad):
        b, i = (int(v) for v in np.argwhere(bad)[0])
        name = LQR_WEIGHT_NAMES[i % 3]
        raise ValueError(f"controller {b}: joint {i // 3 + 1} {name} = {float(rows[b, i])!r} "
                         "must be > 0 (an LQR weight)")

