"""The interfaces the closed loop relies on, as ``typing.Protocol`` classes.

Duck typing is the contract: any object with these members works (the package's
plants and controllers, a user's own). The protocols only name that contract for
readers and type checkers; nothing here is checked at run time.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from flexjoint_mj.params import PlantParams

__all__ = ["Plant", "Controller", "KindController"]


@runtime_checkable
class Plant(Protocol):
    """A plant that holds each voltage pair for one control period.

    Attributes
    ----------
    control_period : float
        Time a voltage is held by :meth:`step`, s.
    """

    control_period: float

    def reset(self, x0: Any = None) -> np.ndarray:
        """Set the state ``(10,)`` (rad, rad/s, A) and time 0; return the state."""
        ...

    def step(self, u: Any) -> np.ndarray:
        """Hold the voltages ``u`` ``(2,)`` (V, saturated by the plant) for one period."""
        ...


@runtime_checkable
class Controller(Protocol):
    """A control law from reference and measurement to motor voltages."""

    def __call__(self, q_ref: np.ndarray, dq_ref: np.ndarray, q: np.ndarray,
                 dq: np.ndarray) -> np.ndarray:
        """Return the two motor voltages, V, for references and measured link states."""
        ...


@runtime_checkable
class KindController(Controller, Protocol):
    """A controller of a registered kind (:mod:`flexjoint_mj.kinds`).

    Attributes
    ----------
    kind : str
        The kind's name.
    voltage_limit : float
        The controller's own saturation, V.
    model : PlantParams
        The plant the controller believes in: the constants of its feed-forward, planned
        start and observer wherever it runs (the paper's plant unless set; the loops read
        it through :func:`flexjoint_mj.kinds.files.controller_model`, never handing the
        controller the simulated plant's constants).
    """

    kind: str
    voltage_limit: float
    model: PlantParams

    def to_vector(self) -> np.ndarray:
        """Return the contract parameter vector (joint 1's block, then joint 2's)."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form ``{"controller": kind, ...}``."""
        ...

    def options(self) -> dict[str, Any]:
        """Return the kind's options this controller carries."""
        ...
