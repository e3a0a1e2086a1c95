"""Controller parameter files (JSON) and the registry of controller kinds.

A parameter file (contract) is ``{"controller": KIND, ...}``; what follows the kind
is the kind's business. Fuzzy controllers write ``{"controller": "t1" | "it2",
"joints": [{"mf": [...], "k1": .., "k2": .., "k0": ..}, {...}]}``. Each kind
registers a parser (:func:`register_controller_kind`), so another module can add
one (a PD baseline, say) without touching this file.

Every malformed file raises :class:`ParameterFileError` (a ``ValueError``) whose
message starts with the path and names the JSON location, for instance
``params.json: joints[1].mf[4] = -0.2 (x1 set Z sigma_lower): sigma must be > 0``.
Writes are atomic: a temporary file in the target's directory is renamed over it,
so a failed write never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any, Callable, Mapping

from flexjoint_mj.atomic import atomic_write_bytes
from flexjoint_mj.fuzzy.controller import FuzzyController

__all__ = [
    "ParameterFileError",
    "register_controller_kind",
    "controller_kinds",
    "controller_from_dict",
    "load_controller",
    "save_controller",
    "atomic_write_bytes",
]

Parser = Callable[[Mapping[str, Any]], Any]
_PARSERS: dict[str, Parser] = {}


class ParameterFileError(ValueError):
    """A controller parameter file (or dict) that cannot be used; the message says why."""


def register_controller_kind(kind: str, parse: Parser) -> None:
    """Register ``parse(data) -> controller`` for files whose ``"controller"`` is ``kind``.

    ``parse`` receives the whole decoded JSON object and raises ``ValueError``
    naming the JSON location of any problem. Registering a taken kind raises
    ``ValueError``.
    """
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"controller kind = {kind!r}: must be a non-empty string")
    if kind in _PARSERS:
        raise ValueError(f"controller kind {kind!r} is already registered")
    _PARSERS[kind] = parse


def controller_kinds() -> tuple[str, ...]:
    """Return the registered controller kinds (the package's own ones always included)."""
    _register_builtin_kinds()
    return tuple(_PARSERS)


def _register_builtin_kinds() -> None:
    # The package's other kinds (the PD baseline) register in flexjoint_mj.controllers;
    # importing it here makes a file of any built-in kind load whichever module the
    # caller imported first. Imported lazily: it imports this module.
    import flexjoint_mj.controllers  # noqa: F401


def controller_from_dict(data: Any) -> Any:
    """Return the controller a decoded parameter file describes.

    Raises
    ------
    ParameterFileError
        If the object has no known ``"controller"`` kind or its kind's parser
        refuses it.
    """
    if not isinstance(data, Mapping):
        raise ParameterFileError(
            f"the file holds a JSON {type(data).__name__}: expected an object "
            '{"controller": ..., ...}'
        )
    if "controller" not in data:
        raise ParameterFileError(
            f"missing key 'controller' (one of {', '.join(map(repr, controller_kinds()))})"
        )
    _register_builtin_kinds()
    kind = data["controller"]
    meta = data.get("meta", {})
    if not isinstance(meta, Mapping):
        raise ParameterFileError(
            f"meta = {meta!r}: must be a JSON object (provenance notes), or absent"
        )
    # Provenance (command, seed, version) is the file's, not the controller's: every
    # kind's parser sees the file without it.
    data = {key: value for key, value in data.items() if key != "meta"}
    if not isinstance(kind, str) or kind not in _PARSERS:
        raise ParameterFileError(
            f"controller = {kind!r}: unknown kind; known: "
            f"{', '.join(map(repr, controller_kinds()))}"
        )
    try:
        return _PARSERS[kind](data)
    except ParameterFileError:
        raise
    except ValueError as error:
        raise ParameterFileError(str(error)) from None


def load_controller(path: str | os.PathLike[str]) -> Any:
    """Return the controller stored in the JSON parameter file at ``path``.

    Raises
    ------
    ParameterFileError
        If the file cannot be read, is not JSON, or does not describe a valid
        controller; the message starts with the path.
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
    try:
        return controller_from_dict(data)
    except ParameterFileError as error:
        raise ParameterFileError(f"{path}: {error}") from None


def save_controller(controller: Any, path: str | os.PathLike[str], *,
                    meta: Mapping[str, Any] | None = None) -> None:
    """Write ``controller.to_dict()`` (and ``meta``) to ``path`` as JSON, atomically.

    Parameters
    ----------
    controller
        Any controller with a ``to_dict()`` of the parameter-file form (a
        :class:`FuzzyController`, or another registered kind).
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
    to_dict = getattr(controller, "to_dict", None)
    if not callable(to_dict):
        raise ValueError(
            f"controller {controller!r} has no to_dict(): cannot write it as a parameter file"
        )
    data = dict(to_dict())
    if meta is not None:
        data["meta"] = dict(meta)
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))


for _kind in ("t1", "it2"):
    register_controller_kind(_kind, FuzzyController.from_dict)
