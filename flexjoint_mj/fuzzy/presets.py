"""Named controllers: the scaling factors of the paper's Tables 3 and 4.

The paper prints the scaling factors (Table 3, trial and error; Table 4, after
PSO) but its membership functions survive only as figures (Figs. 4, 5, 11, 12),
which are lost from our copy of the text. Every preset therefore uses the same
documented default shapes, the same on both inputs of both joints:

- means -1, 0, 1 (N, Z, P), the ends and the centre of the normalised universe;
- type 1: ``sigma = 0.5 / sqrt(2 ln 2)`` (about 0.4247), so neighbouring sets cross
  at membership 0.5, halfway between their means;
- type 2: the same means, ``sigma_lower`` and ``sigma_upper`` chosen so that at
  that crossing point (0.5 from a mean) the footprint of uncertainty spans
  memberships 0.4 to 0.6 (``sigma = 0.5 / sqrt(-2 ln mu)``: about 0.3694 and
  0.4947), a footprint around the type-1 set.

Presets ``"table3"`` and ``"table4"`` implement eq. 31 as written, ``x = [k1*z1,
k2*z2]``. docs/paper-corrections.md explains why, on this plant, those gains barely move the arm
and chatter at the voltage limit; they exist so that this can be shown. The
``"...-inverse-k2"`` presets are the alternative reading tried there, ``x2 = z2 / k2``
(k2 replaced by 1/k2), the only one that converged smoothly in the feasibility
study. Other modules can add presets with :func:`register_preset`.
"""

from __future__ import annotations

import dataclasses
import math

from flexjoint_mj.fuzzy.controller import FLC_CLASSES, FuzzyController, JointController
from flexjoint_mj.fuzzy.systems import IT2FLC, T1FLC
from flexjoint_mj.params import PAPER_PLANT

__all__ = [
    "Preset",
    "PRESETS",
    "register_preset",
    "preset",
    "preset_names",
    "DEFAULT_T1_MF",
    "DEFAULT_IT2_MF",
]

Scaling = tuple[float, float, float]  # (k1 in 1/rad, k2 in s/rad, k0 in V)

_MEANS = (-1.0, 0.0, 1.0)
_CROSSING = 0.5  # distance from a mean to where neighbouring sets meet


def _width(grade: float) -> float:
    """Gaussian width whose membership at the crossing point equals ``grade``."""
    return _CROSSING / math.sqrt(-2.0 * math.log(grade))


_SIGMA = _width(0.5)
_SIGMA_LOWER = _width(0.4)
_SIGMA_UPPER = _width(0.6)

DEFAULT_T1_MF = tuple(v for _ in range(2) for m in _MEANS for v in (m, _SIGMA))
"""Default type-1 membership vector (12 values): N, Z, P at -1, 0, 1, crossing at 0.5."""
DEFAULT_IT2_MF = tuple(v for _ in range(2) for m in _MEANS
                       for v in (m, _SIGMA_LOWER, _SIGMA_UPPER))
"""Default type-2 membership vector (18 values): the type-1 sets with a 0.4-0.6 footprint."""


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named pair of scaling-factor sets, one per controller kind.

    Parameters
    ----------
    name : str
        Registry key, e.g. ``"table3"``.
    description : str
        One line: where the numbers come from and how they are read.
    t1, it2 : ((float, float, float), (float, float, float))
        ``(k1, k2, k0)`` of joint 1 and of joint 2 (1/rad, s/rad, V) for the type-1
        and the type-2 controller.
    """

    name: str
    description: str
    t1: tuple[Scaling, Scaling]
    it2: tuple[Scaling, Scaling]

    def controller(self, kind: str = "it2", *, type_reduction: str = "km",
                   voltage_limit: float = PAPER_PLANT.voltage_limit) -> FuzzyController:
        """Return this preset's two-joint controller of ``kind`` with the default MFs.

        Parameters
        ----------
        kind : {"t1", "it2"}
            Controller kind.
        type_reduction : str
            IT2 reducer (ignored for T1).
        voltage_limit : float
            Saturation, V.
        """
        if kind not in FLC_CLASSES:
            raise ValueError(
                f"kind = {kind!r}: the presets hold the paper's fuzzy controllers; use "
                "'t1' or 'it2'"
            )
        flc: T1FLC | IT2FLC
        if kind == "it2":
            flc = IT2FLC(DEFAULT_IT2_MF, type_reduction=type_reduction)
        else:
            flc = T1FLC(DEFAULT_T1_MF)
        first, second = self.it2 if kind == "it2" else self.t1
        return FuzzyController((JointController(flc, *first), JointController(flc, *second)),
                               voltage_limit=voltage_limit)


PRESETS: dict[str, Preset] = {}
"""The preset registry, name to :class:`Preset` (in registration order)."""


def register_preset(entry: Preset) -> Preset:
    """Add ``entry`` to :data:`PRESETS` and return it (``ValueError`` on a taken name)."""
    if entry.name in PRESETS:
        raise ValueError(f"preset {entry.name!r} is already registered")
    PRESETS[entry.name] = entry
    return entry


def preset_names() -> tuple[str, ...]:
    """Return the registered preset names (for command-line choices)."""
    return tuple(PRESETS)


def preset(name: str, kind: str = "it2", *, type_reduction: str = "km",
           voltage_limit: float = PAPER_PLANT.voltage_limit) -> FuzzyController:
    """Return the two-joint controller of preset ``name`` and ``kind``.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or kind.
    """
    if name not in PRESETS:
        raise ValueError(
            f"preset = {name!r}: unknown; known presets: {', '.join(preset_names())}"
        )
    return PRESETS[name].controller(kind, type_reduction=type_reduction,
                                    voltage_limit=voltage_limit)


def _inverse_k2(scaling: tuple[Scaling, Scaling]) -> tuple[Scaling, Scaling]:
    (a1, a2, a0), (b1, b2, b0) = scaling
    return (a1, 1.0 / a2, a0), (b1, 1.0 / b2, b0)


# Table 3: (k1, k2, k0) for joint 1 and (k'1, k'2, k'0) for joint 2.
_TABLE3_T1 = ((0.003, 35.0, 100.0), (0.0027, 25.0, 93.0))  # Table 3, type-1 FLC
_TABLE3_IT2 = ((0.002, 36.0, 105.0), (0.002, 28.0, 111.0))  # Table 3, type-2 FLC
# Table 4: the PSO-optimised scaling factors.
_TABLE4_T1 = ((0.0021, 35.04, 103.5), (0.0017, 33.86, 99.67))  # Table 4, type-1 FLC
_TABLE4_IT2 = ((0.0022, 36.67, 129.67), (0.0018, 37.08, 120.89))  # Table 4, type-2 FLC

register_preset(Preset(
    "table3",
    "Table 3 scaling factors (trial and error), eq. 31 as written; default MFs",
    _TABLE3_T1, _TABLE3_IT2))
register_preset(Preset(
    "table4",
    "Table 4 scaling factors (PSO-optimised), eq. 31 as written; default MFs "
    "(the optimised MFs of Figs. 11-12 are lost)",
    _TABLE4_T1, _TABLE4_IT2))
register_preset(Preset(
    "table3-inverse-k2",
    "alternative reading (docs/paper-corrections.md): Table 3 with x2 = z2/k2, "
    "i.e. k2 replaced by 1/k2",
    _inverse_k2(_TABLE3_T1), _inverse_k2(_TABLE3_IT2)))
register_preset(Preset(
    "table4-inverse-k2",
    "alternative reading (docs/paper-corrections.md): Table 4 with x2 = z2/k2, "
    "i.e. k2 replaced by 1/k2",
    _inverse_k2(_TABLE4_T1), _inverse_k2(_TABLE4_IT2)))
