"""Controller parameter files (JSON), for every registered controller kind.

A parameter file is ``{"controller": KIND, ...}``; what follows the kind is the
kind's business (its record's ``from_dict``). Fuzzy controllers write
``{"controller": "t1" | "it2", "joints": [{"mf": [...], "k1": .., "k2": .., "k0": ..},
{...}]}``, the PD baseline ``{"controller": "pd", "gravity_compensation": false,
"joints": [{"kp": .., "kd": ..}, {...}]}``. Some top-level keys belong to every kind
and are handled here, so no kind's parser sees them: ``"feedforward"`` (``"none"``, the
default, or ``"flatness"``: the controller adds the reference feed-forward wherever
it runs) with ``"feedforward_start"`` (``"reference"``, the default, or ``"planned"``:
the feed-forward starts with a planned start from the scenario's initial state, the
``"flatness+start"`` mode) and ``"feedforward_adaptive"`` (``false``, the default, or
``true``: the feed-forward is corrected by the motors' voltage equations identified
online, the ``"+adaptive"`` modes, :mod:`flexjoint_mj.adaptation`), ``"integral_gain"``
(two numbers >= 0, V/(rad·s), joint 1's and joint 2's integral action on the error,
:mod:`flexjoint_mj.integral`; absent, the default, is none), ``"model"`` (the plant the
controller believes in, a plant-file object as ``--plant-params`` reads it: the constants
of its feed-forward, planned start and observer wherever it runs; absent, the default, is
the paper's plant), ``"observer"`` (an object of
:class:`flexjoint_mj.observer.ObserverSettings` fields: the law acts on the observed error
and the estimated disturbances are cancelled; absent, the default, is none, except for the
LQR kind, whose feedback is the observer's), and ``"meta"``, the file's provenance
(command, seed, version).

A controller carries its model beside its parameters (a ``model`` field of its class,
every kind's: :func:`with_model` sets it, :func:`controller_model` reads it); the loops
resolve it through :func:`controller_model` and never hand a controller the simulated
plant's constants.
The formats are described in ``docs/file-formats.md``.

Every malformed file raises :class:`ParameterFileError` (a ``ValueError``) whose
message starts with the path and names the JSON location, for instance
``params.json: joints[1].mf[4] = -0.2 (x1 set Z sigma_lower): sigma must be > 0``.
Writes are atomic (:mod:`flexjoint_mj.atomic`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
from collections.abc import Mapping
from typing import Any

from flexjoint_mj.atomic import atomic_write_bytes
from flexjoint_mj.feedforward import check_feedforward, is_adaptive, planned_voltages_mode
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain, has_integral
from flexjoint_mj.kinds.registry import KindError, get_kind, is_broken, kind_names
from flexjoint_mj.observer import ObserverSettings
from flexjoint_mj.params import (
    PAPER_PLANT,
    PlantParams,
    check_plant,
    plant_file_data,
    plant_from_data,
)

__all__ = ["ParameterFileError", "controller_from_dict", "controller_to_dict",
           "load_controller", "save_controller", "file_data", "with_feedforward",
           "feedforward_keys", "with_integral", "with_model", "with_observer",
           "controller_model", "FILE_KEYS", "FEEDFORWARD_STARTS"]


class ParameterFileError(ValueError):
    """A controller parameter file (or dict) that cannot be used; the message says why."""


def controller_from_dict(data: Any) -> Any:
    """Return the controller a decoded parameter file describes.

    Parameters
    ----------
    data : object
        The decoded JSON: an object with a ``"controller"`` kind.

    Returns
    -------
    controller
        A controller of that kind.

    Raises
    ------
    ParameterFileError
        If the object has no known ``"controller"`` kind or its kind refuses it.
    """
    if not isinstance(data, Mapping):
        raise ParameterFileError(
            f"the file holds a JSON {type(data).__name__}: expected an object "
            '{"controller": ..., ...}'
        )
    if "controller" not in data:
        raise ParameterFileError(
            f"missing key 'controller' (one of {', '.join(map(repr, kind_names()))})"
        )
    meta = data.get("meta", {})
    if not isinstance(meta, Mapping):
        raise ParameterFileError(
            f"meta = {meta!r}: must be a JSON object (provenance notes), or absent"
        )
    name = data["controller"]
    if not (isinstance(name, str) and (name in kind_names() or is_broken(name))):
        raise ParameterFileError(f"controller = {name!r}: unknown kind; known: "
                                 f"{', '.join(map(repr, kind_names()))}")
    try:
        kind = get_kind(name)
    except KindError as error:
        raise ParameterFileError(f"controller = {name!r}: {error}") from None
    body = {key: value for key, value in data.items() if key not in FILE_KEYS}
    try:
        mode = _file_feedforward(data)
        gains = (check_integral_gain(data["integral_gain"]) if "integral_gain" in data
                 else NO_INTEGRAL)
        model = _file_model(data)
        observer = (ObserverSettings.from_dict(data["observer"]) if "observer" in data
                    else None)
        controller = kind.from_dict(body)
        controller = with_feedforward(controller, mode) if mode != "none" else controller
        controller = with_model(controller, model) if model != PAPER_PLANT else controller
        controller = with_observer(controller, observer) if observer is not None else controller
        return with_integral(controller, gains) if has_integral(gains) else controller
    except ParameterFileError:
        raise
    except ValueError as error:
        raise ParameterFileError(str(error)) from None


FILE_KEYS = ("meta", "feedforward", "feedforward_start", "feedforward_adaptive",
             "integral_gain", "model", "observer")
"""The top-level keys every kind's file may carry, which no kind's parser sees."""

FEEDFORWARD_STARTS = ("reference", "planned")
"""``"feedforward_start"`` of a file: the flatness feed-forward from the reference's own
state (the default), or after a planned start (the ``"flatness+start"`` mode)."""


def feedforward_keys(mode: str) -> dict[str, str]:
    """Return the file keys of feed-forward ``mode`` (none for ``"none"``, the default).

    ``"flatness+start"`` is written ``"feedforward": "flatness"`` with
    ``"feedforward_start": "planned"``, and an adaptive mode adds
    ``"feedforward_adaptive": true``, so that ``"feedforward"`` keeps its two values.
    """
    keys: dict[str, Any] = {"feedforward_adaptive": True} if is_adaptive(mode) else {}
    mode = planned_voltages_mode(mode)
    if mode == "none":
        return {}
    if mode == "flatness+start":
        return {"feedforward": "flatness", "feedforward_start": "planned", **keys}
    return {"feedforward": mode, **keys}


def _file_feedforward(data: Mapping[str, Any]) -> str:
    """The feed-forward mode a file's keys say (see :func:`feedforward_keys`)."""
    mode = check_feedforward(data.get("feedforward", "none"))
    start = data.get("feedforward_start", "reference")
    if start not in FEEDFORWARD_STARTS:
        raise ParameterFileError(f"feedforward_start = {start!r}: choose one of "
                                 f"{', '.join(map(repr, FEEDFORWARD_STARTS))}")
    adaptive = data.get("feedforward_adaptive", False)
    if not isinstance(adaptive, bool):
        raise ParameterFileError(f"feedforward_adaptive = {adaptive!r}: give true or false")
    if start == "planned":
        if mode != "flatness":
            raise ParameterFileError(f"feedforward_start = 'planned' needs feedforward "
                                     f"'flatness', not {mode!r}")
        mode = "flatness+start"
    if adaptive and not is_adaptive(mode):
        if mode == "none":
            raise ParameterFileError("feedforward_adaptive = true needs feedforward "
                                     "'flatness', not 'none'")
        mode += "+adaptive"
    return mode


def _file_model(data: Mapping[str, Any]) -> PlantParams:
    """The plant a file's ``"model"`` describes (absent: the paper's)."""
    if "model" not in data:
        return PAPER_PLANT
    try:
        return plant_from_data(data["model"])
    except ValueError as error:
        raise ParameterFileError(f"model: {error}") from None


def controller_model(controller: Any, override: PlantParams | None = None) -> PlantParams:
    """Return the plant ``controller`` believes in: what every loop gives its model.

    The one resolution of "the controller's model", for the constants of its
    feed-forward, planned start, adaptive feed-forward's prior and observer: the
    ``override`` a caller passes explicitly (a loop's ``feedforward_model``), else the
    controller's own ``model`` (a parameter file's ``"model"``), else the paper's plant
    (a controller that carries none: a plain function, a kind without the field). Never
    the simulated plant's constants.

    Parameters
    ----------
    controller : controller
        Any controller.
    override : PlantParams, optional
        The model to use instead of the controller's own.

    Returns
    -------
    PlantParams

    Raises
    ------
    ValueError
        If ``override`` or the controller's ``model`` is not a :class:`PlantParams`.
    """
    if override is not None:
        return check_plant(override, "feedforward_model")
    own = getattr(controller, "model", None)
    return PAPER_PLANT if own is None else check_plant(own, f"{type(controller).__name__}.model")


def with_model(controller: Any, model: PlantParams) -> Any:
    """Return ``controller`` believing in the plant ``model`` (its feed-forward's, start's, ...).

    Parameters
    ----------
    controller : controller
        A controller whose class is a dataclass with a ``model`` field (every built-in
        kind's and :func:`~flexjoint_mj.kinds.joint_law_kind`'s).
    model : PlantParams
        The plant it believes in (a PD's gravity compensation uses it too).

    Returns
    -------
    controller
        A copy with the new model (the same object if it already has it).

    Raises
    ------
    ValueError
        If ``model`` is not a :class:`PlantParams`, or the controller carries no model.
    """
    return _replaced(controller, "model", check_plant(model))


def _replaced(controller: Any, name: str, value: Any) -> Any:
    """``controller`` with its dataclass field ``name`` set to ``value`` (itself if equal)."""
    if getattr(controller, name, None) == value:
        return controller
    fields = ({f.name for f in dataclasses.fields(controller)}
              if dataclasses.is_dataclass(controller) else set())
    if name not in fields:
        raise ValueError(f"{type(controller).__name__} controllers carry no {name} setting: "
                         f"give the kind's controller class a {name!r} field")
    return dataclasses.replace(controller, **{name: value})


def with_feedforward(controller: Any, mode: str) -> Any:
    """Return ``controller`` with its reference feed-forward set to ``mode``.

    Parameters
    ----------
    controller : controller
        A controller whose class is a dataclass with a ``feedforward`` field (every
        kind of the package; :class:`flexjoint_mj.kinds.generic.JointLawController`).
    mode : str (one of :data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`)
        The feed-forward.

    Returns
    -------
    controller
        A copy with the new mode.

    Raises
    ------
    ValueError
        For an unknown mode, or a controller that carries no feed-forward setting.
    """
    return _replaced(controller, "feedforward", check_feedforward(mode))


def with_integral(controller: Any, gains: Any) -> Any:
    """Return ``controller`` with the integral gains ``gains``, V/(rad·s).

    Parameters
    ----------
    controller : controller
        A controller whose class is a dataclass with an ``integral_gain`` field (every
        built-in kind's and :func:`~flexjoint_mj.kinds.joint_law_kind`'s).
    gains : sequence of two floats
        Joint 1's and joint 2's gain, >= 0 (:mod:`flexjoint_mj.integral`).

    Raises
    ------
    ValueError
        On gains that are not two finite numbers >= 0, or a controller that carries no
        integral gain.
    """
    return _replaced(controller, "integral_gain", check_integral_gain(gains))


def with_observer(controller: Any, settings: Any) -> Any:
    """Return ``controller`` with its observer-based feedback set to ``settings``.

    Parameters
    ----------
    controller : controller
        A controller whose class is a dataclass with an ``observer`` field (every
        built-in kind's and :func:`~flexjoint_mj.kinds.joint_law_kind`'s).
    settings : ObserverSettings or None
        The observer (:mod:`flexjoint_mj.observer`); None for none.

    Raises
    ------
    ValueError
        On settings that are not ObserverSettings, or a controller without the field.
    """
    if settings is not None and not isinstance(settings, ObserverSettings):
        raise ValueError(f"observer is a {type(settings).__name__}: give ObserverSettings")
    return _replaced(controller, "observer", settings)


def controller_to_dict(controller: Any) -> dict[str, Any]:
    """Return a controller's parameter-file form, its feed-forward, integral and model included.

    Raises
    ------
    ValueError
        If the controller has no ``to_dict()``.
    """
    to_dict = getattr(controller, "to_dict", None)
    if not callable(to_dict):
        raise ValueError(
            f"controller {controller!r} has no to_dict(): cannot write it as a parameter file"
        )
    data = dict(to_dict())
    data.update(feedforward_keys(getattr(controller, "feedforward", "none")))
    gains = getattr(controller, "integral_gain", NO_INTEGRAL)
    if has_integral(gains):
        data["integral_gain"] = list(check_integral_gain(gains))
    model = controller_model(controller)
    if model != PAPER_PLANT:
        data["model"] = plant_file_data(model)
    observer = getattr(controller, "observer", None)
    if observer is not None:
        data["observer"] = observer.to_dict()
    return data


def file_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return the decoded JSON object of a parameter file, ``"meta"`` included.

    Raises
    ------
    ParameterFileError
        If the file cannot be read or is not a JSON object; the message starts with
        the path.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ParameterFileError(f"{path}: cannot read the file ({error})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ParameterFileError(
            f"{path}: not valid JSON ({error.msg} at line {error.lineno}, "
            f"column {error.colno})") from None
    if not isinstance(data, dict):
        raise ParameterFileError(
            f"{path}: the file holds a JSON {type(data).__name__}: expected an object "
            '{"controller": ..., ...}'
        )
    return data


def load_controller(path: str | os.PathLike[str]) -> Any:
    """Return the controller stored in the JSON parameter file at ``path``.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    controller
        A controller of the file's kind.

    Raises
    ------
    ParameterFileError
        If the file cannot be read, is not JSON, or does not describe a valid
        controller; the message starts with the path.
    """
    data = file_data(path)
    try:
        return controller_from_dict(data)
    except ParameterFileError as error:
        raise ParameterFileError(f"{pathlib.Path(path)}: {error}") from None


def save_controller(controller: Any, path: str | os.PathLike[str], *,
                    meta: Mapping[str, Any] | None = None) -> None:
    """Write ``controller.to_dict()`` (and ``meta``) to ``path`` as JSON, atomically.

    Parameters
    ----------
    controller : controller
        Any controller with a ``to_dict()`` of the parameter-file form.
    path : path-like
        Target file; its directory must exist.
    meta : mapping, optional
        Provenance written under the top-level key ``"meta"`` (the command, seed and
        version that produced the controller); loading ignores it.

    Raises
    ------
    ValueError
        If the controller has no ``to_dict()`` or its dict is not plain finite JSON.
    OSError
        If the directory does not exist or cannot be written.
    """
    data = controller_to_dict(controller)
    if meta is not None:
        data["meta"] = dict(meta)
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))
