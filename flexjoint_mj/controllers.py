"""Every controller kind in one place: parameter files, presets and shipped tunings.

The fuzzy package registers ``"t1"`` and ``"it2"`` with the parameter-file loader;
this module adds the PD baseline (``"pd"``), so loading a file through here knows
every kind. Importing it costs no numba compilation.

Shipped tunings live in ``flexjoint_mj/data/tuned/<kind>.json``: the best
controller of the reproduction study's full run (``python -m flexjoint_mj.reproduce``;
each file's ``meta`` records the command, seed and package version that produced
it). They are the defaults of the ``simulate`` command.
"""

from __future__ import annotations

import pathlib
from typing import Any

from flexjoint_mj.baselines import PDController
from flexjoint_mj.fuzzy import files as _files
from flexjoint_mj.fuzzy.files import ParameterFileError
from flexjoint_mj.fuzzy.presets import preset, preset_names

__all__ = [
    "ParameterFileError",
    "TUNED_DIR",
    "controller_kinds",
    "load_controller",
    "save_controller",
    "controller_from_dict",
    "shipped_controller",
    "resolve_controller",
    "preset_names",
]

TUNED_DIR = pathlib.Path(__file__).resolve().parent / "data" / "tuned"

if "pd" not in _files.controller_kinds():
    _files.register_controller_kind("pd", PDController.from_dict)

controller_kinds = _files.controller_kinds
load_controller = _files.load_controller
save_controller = _files.save_controller
controller_from_dict = _files.controller_from_dict


def shipped_controller(kind: str) -> Any:
    """Return the shipped tuned controller of ``kind`` (``"t1"``, ``"it2"``, ``"pd"``).

    Raises
    ------
    ParameterFileError
        If no tuned file is shipped for ``kind`` or it cannot be loaded.
    """
    path = TUNED_DIR / f"{kind}.json"
    if not path.is_file():
        shipped = sorted(p.stem for p in TUNED_DIR.glob("*.json"))
        raise ParameterFileError(
            f"no shipped tuning for controller {kind!r} (shipped: "
            f"{', '.join(shipped) or 'none'}); give --params FILE or --preset NAME"
        )
    return load_controller(path)


def resolve_controller(
    kind: str | None = None, *, params_file=None, preset_name: str | None = None
) -> Any:
    """Return the controller a command line asks for.

    Parameters
    ----------
    kind : "t1", "it2", "pd", or None
        Controller kind; None means the file's kind with ``params_file``, else "it2".
    params_file : path-like, optional
        A parameter file; its kind must agree with ``kind`` when both are given.
    preset_name : str, optional
        A preset of the paper's tables (fuzzy kinds only).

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
        return controller
    kind = kind or "it2"
    if preset_name is not None:
        if kind == "pd":
            raise ValueError("presets hold the paper's fuzzy controllers: use t1 or it2")
        return preset(preset_name, kind)
    return shipped_controller(kind)
