"""flexjoint_mj: an electrically driven two-link flexible-joint robot in MuJoCo,
controlled through its motor voltages by type-1 and interval type-2 fuzzy
controllers tuned by particle swarm optimisation.

The front door: the names a user needs, each loaded on first use, so that
``import flexjoint_mj as fj`` costs neither MuJoCo's nor numba's import.

>>> import flexjoint_mj as fj
>>> result = fj.run(fj.shipped_controller("it2", "tracking"), fj.get_scenario("tracking"))
>>> result.metrics.mrse  # doctest: +SKIP

- ``run``: one closed-loop run with its metrics (the library function behind
  ``python -m flexjoint_mj.simulate``);
- ``simulate_batch``: many closed loops at once, compiled, on the twin or MuJoCo;
- ``get_scenario``, ``load_controller``, ``shipped_controller``, ``get_kind``;
- ``PlantParams``: the plant's constants (``PlantParams()`` is the paper's arm);
- ``tune_controller``: the swarm on the batched simulator.

The command modules keep their own names: ``flexjoint_mj.simulate`` is the
simulate command's module (which is why the run function is ``run``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# Public name -> (module, attribute): the one table of the front door.
_FRONT = {
    "run": ("flexjoint_mj.simulation", "simulate"),
    "simulate_batch": ("flexjoint_mj.twin", "simulate_batch"),
    "get_scenario": ("flexjoint_mj.scenarios", "get_scenario"),
    "load_controller": ("flexjoint_mj.kinds.files", "load_controller"),
    "shipped_controller": ("flexjoint_mj.controllers", "shipped_controller"),
    "get_kind": ("flexjoint_mj.kinds.registry", "get_kind"),
    "PlantParams": ("flexjoint_mj.params", "PlantParams"),
    "tune_controller": ("flexjoint_mj.tuning", "tune_controller"),
}

__all__ = ["__version__", "run", "simulate_batch", "get_scenario", "load_controller",
           "shipped_controller", "get_kind", "PlantParams", "tune_controller"]

if TYPE_CHECKING:  # what a type checker and an editor see; nothing is imported at run time
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.kinds.files import load_controller
    from flexjoint_mj.kinds.registry import get_kind
    from flexjoint_mj.params import PlantParams
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.simulation import simulate as run
    from flexjoint_mj.tuning import tune_controller
    from flexjoint_mj.twin import simulate_batch


def __getattr__(name: str) -> Any:
    try:
        module, attribute = _FRONT[name]
    except KeyError:
        raise AttributeError(f"module 'flexjoint_mj' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_FRONT))
