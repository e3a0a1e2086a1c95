"""Choose MuJoCo's off-screen OpenGL backend before ``mujoco`` is first imported.

MuJoCo reads ``MUJOCO_GL`` once, when the ``mujoco`` module is imported, so the
choice has to be made here, on import of this package. A value the user set is
kept. Otherwise EGL is preferred (headless, works with Mesa's software driver),
then OSMesa; the probe only looks for the shared libraries, it creates no context
and costs microseconds. When neither library exists ``MUJOCO_GL`` stays unset and
:func:`missing_backend_message` says what to install.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

__all__ = ["select_backend", "missing_backend_message"]

# Library names as ctypes.util.find_library knows them, in order of preference.
_CANDIDATES = (("egl", "EGL"), ("osmesa", "OSMesa"))


def select_backend() -> str | None:
    """Set ``MUJOCO_GL`` if unset and return the backend in use (or None)."""
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    if not sys.platform.startswith("linux"):
        return None  # macOS and Windows render through their native backends.
    for backend, library in _CANDIDATES:
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None


def missing_backend_message() -> str:
    """One line telling the user how to get an off-screen GL backend."""
    return (
        "no off-screen OpenGL backend found: install EGL (Debian/Ubuntu: "
        "'apt install libegl1 libgl1-mesa-dri') or OSMesa ('apt install libosmesa6'), "
        "or set MUJOCO_GL"
    )
