"""The controllers a command line can ask for: shipped tunings, presets, parameter files.

Parameter files of every registered kind load through here (the kinds and their
files are :mod:`flexjoint_mj.kinds`). Importing it costs no numba compilation.

Shipped tunings, the defaults of the ``simulate`` command, come in two sets
(:data:`TUNINGS`):

- ``"paper"``: ``flexjoint_mj/data/tuned/paper/<kind>.json``, the paper's procedure
  (tuned on the set point by its MRSE alone, no feed-forward), the best seed of the
  reproduction study's full run per kind (t1, it2, pd, pd-gravity); the reproduction
  uses these, whatever the scenario;
- ``"deployable"``: ``flexjoint_mj/data/tuned/deployable/<scenario>/<kind>.json``,
  tuned per scenario with the deployable objective and reference feed-forward
  (:mod:`flexjoint_mj.objectives`), for t1, it2 and pd.

Each file's ``meta`` records the command, seed and package version that produced it.
"""

from __future__ import annotations

import pathlib
from typing import Any

from flexjoint_mj.fuzzy.presets import PRESETS, preset, preset_names
from flexjoint_mj.kinds.files import (
    ParameterFileError,
    controller_from_dict,
    load_controller,
    save_controller,
    with_feedforward,
)
from flexjoint_mj.kinds.registry import kind_names

__all__ = [
    "ParameterFileError",
    "TUNED_DIR",
    "controller_kinds",
    "load_controller",
    "save_controller",
    "controller_from_dict",
    "shipped_controller",
    "tuned_path",
    "TUNINGS",
    "resolve_controller",
    "preset_names",
]

TUNED_DIR = pathlib.Path(__file__).resolve().parent / "data" / "tuned"

TUNINGS = ("deployable", "paper")
"""The shipped sets of tunings (see the module docstring)."""

controller_kinds = kind_names


def tuned_path(kind: str, scenario: str = "setpoint", *, tuning: str = "deployable"
               ) -> pathlib.Path:
    """Return the file of a shipped tuning (it may not exist; :func:`shipped_controller` checks).

    Parameters
    ----------
    kind : str
        Controller kind, or ``"pd-gravity"`` for the paper set's gravity-compensated PD.
    scenario : str
        Scenario it was tuned on (the deployable set; the paper set has one per kind).
    tuning : {"deployable", "paper"}
        Which set.

    Returns
    -------
    pathlib.Path
    """
    if tuning not in TUNINGS:
        raise ValueError(f"tuning = {tuning!r}: choose one of {', '.join(TUNINGS)}")
    if tuning == "paper":
        return TUNED_DIR / "paper" / f"{kind}.json"
    return TUNED_DIR / "deployable" / scenario / f"{kind}.json"


def shipped_controller(kind: str, scenario: str = "setpoint", *,
                       tuning: str = "deployable") -> Any:
    """Return a shipped tuned controller.

    Parameters
    ----------
    kind : str
        Controller kind (``"t1"``, ``"it2"``, ``"pd"``; the paper set also has
        ``"pd-gravity"``).
    scenario : str
        The scenario it was tuned for: the deployable set has one tuning per scenario;
        the paper set's, tuned on the set point as the paper did, serve every scenario.
    tuning : {"deployable", "paper"}
        The deployable set (default) or the paper procedure's.

    Returns
    -------
    controller

    Raises
    ------
    ParameterFileError
        If no such tuning is shipped or it cannot be loaded; the message lists what is.
    """
    path = tuned_path(kind, scenario, tuning=tuning)
    if not path.is_file():
        shipped = sorted(str(p.relative_to(TUNED_DIR / tuning).with_suffix(""))
                         for p in (TUNED_DIR / tuning).rglob("*.json"))
        where = f"{tuning} tuning" + ("" if tuning == "paper" else f" for {scenario}")
        raise ParameterFileError(
            f"no shipped {where} of controller {kind!r} (shipped {tuning} tunings: "
            f"{', '.join(shipped) or 'none'}); give --params FILE or --preset NAME"
        )
    return load_controller(path)


def resolve_controller(
    kind: str | None = None, *, params_file=None, preset_name: str | None = None,
    scenario: str = "setpoint", tuning: str = "deployable", feedforward: str | None = None,
) -> Any:
    """Return the controller a command line asks for.

    Parameters
    ----------
    kind : str or None
        Controller kind; None means the file's kind with ``params_file``, else "it2".
    params_file : path-like, optional
        A parameter file; its kind must agree with ``kind`` when both are given.
    preset_name : str, optional
        A preset of the paper's tables (for the kinds the presets are made of).
    scenario : str
        The scenario to run: picks the shipped tuning of the deployable set.
    tuning : {"deployable", "paper"}
        Which shipped set, when neither a file nor a preset is given.
    feedforward : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`) or None
        Overrides the controller's own reference feed-forward (None keeps it).

    Returns
    -------
    controller

    Raises
    ------
    ValueError
        For conflicting or unknown choices; the message says which.
    """
    if params_file is not None and preset_name is not None:
        raise ValueError("give either --params or --preset, not both")
    if params_file is not None:
        controller = load_controller(params_file)
        if kind is not None and controller.kind != kind:
            raise ValueError(
                f"{params_file}: holds a {controller.kind!r} controller but "
                f"--controller {kind} was asked for"
            )
    elif preset_name is not None:
        if preset_name not in PRESETS:
            raise ValueError(f"unknown preset {preset_name!r}; known: {', '.join(preset_names())}")
        controller = preset(preset_name, kind or "it2")
    else:
        controller = shipped_controller(kind or "it2", scenario, tuning=tuning)
    return controller if feedforward is None else with_feedforward(controller, feedforward)
