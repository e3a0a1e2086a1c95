"""A batch of controllers of one kind, as the parameter matrix the twin runs.

Definition apart from evaluation: :class:`ControllerBatch` only describes B
controllers (their kind, their parameter vectors, their voltage limit and the kind's
options they share); the twin evaluates them through the kind's
:class:`~flexjoint_mj.kinds.TwinLaw`. A vector is the kind's contract layout, joint
1's block then joint 2's (30 values T1, 42 IT2, ``[kp1, kd1, kp2, kd2]`` PD).
"""

from __future__ import annotations

import math
import types
from collections.abc import Sequence
from typing import Any

import numpy as np

from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.integral import NO_INTEGRAL
from flexjoint_mj.kinds.files import controller_model
from flexjoint_mj.kinds.registry import KindError, get_kind
from flexjoint_mj.params import PAPER_PLANT, PlantParams, check_plant

__all__ = ["ControllerBatch"]


class ControllerBatch:
    """B controllers of one kind, one parameter vector each.

    Parameters
    ----------
    kind : str
        A registered controller kind (``"t1"``, ``"it2"``, ``"pd"``, a plug-in's).
    vectors : array_like, shape ``(..., dims)``
        One contract vector per controller; any leading axes, which the twin's
        results keep. Stored as a read-only copy.
    voltage_limit : float
        The controllers' own saturation, V (default the paper's 40 V, section 7).
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        The reference feed-forward the controllers add (:mod:`flexjoint_mj.feedforward`).
    integral_gain : array_like, shape ``(2,)`` or ``(..., 2)``, optional
        The integral gains of both joints, V/(rad·s) (:mod:`flexjoint_mj.integral`), for
        all controllers or one pair per controller (the vectors' leading shape); default
        none (zeros). Stored as ``integral_gains``, one pair per controller.
    model : PlantParams, optional
        The plant the controllers believe in (their feed-forward's, planned start's,
        adaptive prior's; :func:`flexjoint_mj.kinds.files.controller_model`); default the
        paper's. A kind with an option named ``model`` (the PD's gravity compensation)
        gets this one in it: the two are one setting.
    observer : ObserverSettings, optional
        The observer-based feedback the controllers run with (:mod:`flexjoint_mj.observer`),
        shared by the batch; None (the default) for none, except for a kind whose feedback
        is the observer's (the LQR kind), which then gets the default settings.
    **options
        The kind's options (``type_reduction="exact"`` for IT2,
        ``gravity_compensation=True`` for PD, ...); the kind's defaults otherwise.
        Each is also readable as an attribute (``batch.type_reduction``).

    Raises
    ------
    ValueError
        On an unknown kind or option, a wrong vector length, a non-finite value, or
        a vector the kind refuses (the message names the controller and the value).
    """

    __slots__ = ("kind", "vectors", "voltage_limit", "feedforward", "integral_gains",
                 "model", "observer", "options", "spec", "_law")

    def __init__(self, kind: str, vectors: Any, *,
                 voltage_limit: float = PAPER_PLANT.voltage_limit, feedforward: str = "none",
                 integral_gain: Any = None, model: PlantParams | None = None,
                 observer: Any = None, **options: Any) -> None:
        try:
            spec = get_kind(kind)
        except KindError as error:
            raise ValueError(f"kind = {kind!r}: {error}") from None
        limit = float(voltage_limit)
        if not (math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"voltage_limit = {voltage_limit!r}: must be finite and > 0 V")
        model = PAPER_PLANT if model is None else check_plant(model)
        if "model" in spec.options:
            options = {**options, "model": model}
        values = types.MappingProxyType(spec.option_values(**options))
        array = np.array(vectors, dtype=float)
        if array.ndim == 0 or array.shape[-1] != spec.dims:
            raise ValueError(
                f"vectors have shape {array.shape}: the last axis must hold the "
                f"{spec.dims} values of a {spec.name} controller"
            )
        if array.size == 0:
            raise ValueError("vectors hold no controller: give at least one row")
        rows = array.reshape(-1, spec.dims)
        bad = ~np.isfinite(rows)
        if np.any(bad):
            b, i = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"controller {b}: vectors value {i} = {float(rows[b, i])!r} must be finite")
        spec.check_vectors(rows)
        array.setflags(write=False)
        feedforward = check_feedforward(feedforward)
        gains = _integral_gains(integral_gain, array.shape[:-1])
        observer = _observer(observer, spec)
        for name, value in (("kind", spec.name), ("vectors", array), ("voltage_limit", limit),
                            ("feedforward", feedforward), ("integral_gains", gains),
                            ("model", model), ("observer", observer), ("options", values),
                            ("spec", spec), ("_law", None)):
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"ControllerBatch is read-only: cannot set {name!r}")

    def __getattr__(self, name: str) -> Any:
        # Only reached for names that are not slots: the kind's options.
        options = object.__getattribute__(self, "options")
        if name in options:
            return options[name]
        raise AttributeError(f"ControllerBatch of kind {self.kind!r} has no attribute {name!r}")

    def __reduce__(self):
        # Rebuilt through the constructor (validation included) when pickled, e.g. to
        # send a batch to another process.
        return (_rebuild, (self.kind, self.vectors, self.voltage_limit, self.feedforward,
                           dict(self.options), self.integral_gains, self.model, self.observer))

    def __repr__(self) -> str:
        return f"ControllerBatch({self.kind!r}, shape={self.shape}, options={dict(self.options)})"

    @property
    def dims(self) -> int:
        """Length of one controller's vector (both joints)."""
        return self.spec.dims

    @property
    def per_joint(self) -> int:
        """Length of one joint's block of the vector."""
        return self.spec.dims // 2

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

    def joint_rows(self) -> np.ndarray:
        """Return the vectors as a C-contiguous ``(B, 2, dims / 2)`` array of joint blocks."""
        return np.ascontiguousarray(self.vectors.reshape(self.size, 2, self.per_joint))

    def integral_rows(self) -> np.ndarray:
        """Return the integral gains as a C-contiguous ``(B, 2)`` matrix, V/(rad·s)."""
        return np.ascontiguousarray(self.integral_gains.reshape(self.size, 2))

    def feedback_rows(self, model: PlantParams, period_s: float) -> np.ndarray | None:
        """Return each controller's observer-based feedback, ``(B, 2, 16)``, or None.

        Per joint the state gains (14, :class:`flexjoint_mj.observer.FeedbackGains`) and
        the integral gains (2), from the controllers' own ``model``; None for a batch
        without an observer.
        """
        if self.observer is None:
            return None
        from flexjoint_mj.observer import N_ESTIMATE, feedback_row, no_state_feedback

        if self.spec.observer_feedback is not None:
            rows = np.asarray(self.spec.observer_feedback(self.rows(), model, period_s,
                                                          self.observer), dtype=float)
            if rows.shape != (self.size, 2, N_ESTIMATE + 2) or not np.all(np.isfinite(rows)):
                raise ValueError(f"controller kind {self.kind!r}: observer_feedback gave shape "
                                 f"{rows.shape}, expected {(self.size, 2, N_ESTIMATE + 2)} "
                                 "finite values")
            return np.ascontiguousarray(rows)
        row = feedback_row(no_state_feedback(model, self.observer.operating_point_rad))
        return np.ascontiguousarray(np.broadcast_to(row, (self.size, 2, N_ESTIMATE + 2)))

    def law(self):
        """Return the kind's :class:`~flexjoint_mj.kinds.TwinLaw` for this batch's options."""
        if self._law is None:
            object.__setattr__(self, "_law", self.spec.twin_law(**self.options))
        return self._law

    def json_options(self) -> dict[str, Any]:
        """Return the options that are plain JSON values (for records)."""
        return {name: value for name, value in self.options.items()
                if value is None or isinstance(value, (str, bool, int, float))}

    @classmethod
    def from_controllers(cls, controllers: Sequence[Any], **settings: Any) -> ControllerBatch:
        """Return the batch of controller objects of one kind with the same options.

        Parameters
        ----------
        controllers : sequence of controllers
            Controllers with ``kind``, ``to_vector()``, ``options()`` and
            ``voltage_limit`` (every kind's controllers have them), and the model they
            believe in (:func:`~flexjoint_mj.kinds.files.controller_model`).
        **settings
            Options, ``voltage_limit`` or ``model`` overriding the controllers' own.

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
        first = controllers[0]

        def shared(controller):
            return (controller.options(), controller.voltage_limit,
                    getattr(controller, "feedforward", "none"), controller_model(controller),
                    getattr(controller, "observer", None))

        options, limit, feedforward, model, observer = shared(first)
        if any(shared(c) != (options, limit, feedforward, model, observer)
               for c in controllers[1:]):
            raise ValueError("the controllers of one batch must share their options (type "
                             "reducer, gravity compensation, ...), voltage limit, "
                             "feed-forward, model and observer")
        vectors = np.stack([np.asarray(c.to_vector(), dtype=float) for c in controllers])
        gains = np.array([getattr(c, "integral_gain", NO_INTEGRAL) for c in controllers],
                         dtype=float)
        merged = {**options, "voltage_limit": limit, "feedforward": feedforward,
                  "integral_gain": gains, "model": model, "observer": observer, **settings}
        return cls(kinds.pop(), vectors, **merged)


def _integral_gains(value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The batch's integral gains ``shape + (2,)``, read-only, from one pair or one each."""
    if value is None:
        gains = np.zeros(shape + (2,))
    else:
        try:
            gains = np.array(np.broadcast_to(np.asarray(value, dtype=float), shape + (2,)))
        except (TypeError, ValueError):
            raise ValueError(f"integral_gain has shape {np.shape(value)}: give one pair "
                             f"(2,) or one per controller {shape + (2,)}, V/(rad·s)") from None
        bad = ~(np.isfinite(gains) & (gains >= 0.0))
        if np.any(bad):
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"integral_gain{list(index)} = {float(gains[index])!r}: must be "
                             "finite and >= 0 V/(rad·s)")
    gains.setflags(write=False)
    return gains


def _observer(value: Any, spec: Any) -> Any:
    """The batch's observer settings: None, or ObserverSettings (a kind that needs one gets
    the defaults)."""
    if value is None and spec.observer_feedback is None:
        return None
    from flexjoint_mj.observer import ObserverSettings

    if value is None:
        return ObserverSettings()
    if not isinstance(value, ObserverSettings):
        raise ValueError(f"observer is a {type(value).__name__}: give "
                         "flexjoint_mj.observer.ObserverSettings or None")
    return value


def _rebuild(kind: str, vectors: np.ndarray, voltage_limit: float, feedforward: str,
             options: dict[str, Any], integral_gains: np.ndarray | None = None,
             model: PlantParams | None = None, observer: Any = None) -> ControllerBatch:
    options = dict(options)
    own = options.pop("model", None)  # a kind's model option is the batch's model
    return ControllerBatch(kind, vectors, voltage_limit=voltage_limit, feedforward=feedforward,
                           integral_gain=integral_gains, model=own if model is None else model,
                           observer=observer, **options)
