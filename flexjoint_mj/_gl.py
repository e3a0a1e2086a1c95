"""MuJoCo's off-screen OpenGL backend, chosen when the first frame is rendered.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is imported, and loads that backend
there and then: an unknown value (``bogus``) raises, and a backend whose library is
missing (``osmesa`` without OSMesa) fails inside PyOpenGL, so a bad value would stop
every command at import, even those that render nothing (``simulate --json``,
``tune``). Instead, :func:`import_mujoco` (run by every module of the package before
it first imports ``mujoco``: the plant package, the renderer) imports ``mujoco`` with
GL switched off, puts the user's ``MUJOCO_GL`` back as it was, and
leaves a stand-in in MuJoCo's GL slot (``mujoco.rendering.classic.gl_context.GLContext``,
which ``mujoco.Renderer`` reads each time it makes a context). The first renderer
that needs a context makes the stand-in choose the real backend (:func:`backend_class`):

- ``MUJOCO_GL`` set: that backend, or :class:`RenderingUnavailable` naming the
  backends this machine has;
- unset: EGL (headless, works with Mesa's software driver), then OSMesa, whichever
  library is found first (the probe looks for the shared library only).

The choice then replaces the stand-in, so later renderers use the backend directly,
and code of the user's own that renders with ``mujoco`` after the package imported it
works the same way (``import flexjoint_mj`` alone imports neither MuJoCo nor numba).
:func:`check_rendering` makes one tiny context, so that a command can refuse before
its work when rendering cannot work.
If ``mujoco`` was imported before ``flexjoint_mj``, its own choice stands.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import importlib
import os
import sys

__all__ = ["RenderingUnavailable", "import_mujoco", "available_backends", "backend_class",
           "check_rendering", "missing_backend_message"]

# MuJoCo's own words for "no GL" and "the default backend" (its gl_context module).
_OFF = ("disable", "disabled", "off", "false", "0")
_DEFAULT = ("", "enable", "enabled", "on", "true", "1")
# Off-screen backends on Linux, in order of preference: MUJOCO_GL value, library name
# as ctypes.util.find_library knows it, module of mujoco with the GLContext.
_LINUX = (("egl", "EGL", "mujoco.egl"), ("osmesa", "OSMesa", "mujoco.osmesa"))
# Backends that need a display (a window system); valid values, never probed.
_WINDOWED = {"glfw": "mujoco.glfw", "glx": "mujoco.glfw"}
_NATIVE = {"darwin": {"cgl": "mujoco.cgl", "glfw": "mujoco.glfw"},
           "win32": {"wgl": "mujoco.glfw", "glfw": "mujoco.glfw"}}

# MUJOCO_GL value -> (backend name, GLContext class), and the backends shown to work.
_chosen: dict[str, tuple[str, type]] = {}
_checked: set[str] = set()


class RenderingUnavailable(RuntimeError):
    """No working off-screen OpenGL backend; the message names those this machine has."""


def import_mujoco() -> None:
    """Import ``mujoco`` with GL off and leave the backend to the first renderer.

    Does nothing if ``mujoco`` is imported already. ``MUJOCO_GL`` is left as the user
    set it (or unset).
    """
    if "mujoco" in sys.modules:
        return
    user = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco
        from mujoco.rendering.classic import gl_context
    finally:
        if user is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = user
    gl_context.GLContext = _DeferredContext
    mujoco.GLContext = _DeferredContext


class _DeferredContext:
    """MuJoCo's GL context class until a renderer needs one: then the real backend's."""

    def __new__(cls, width: int, height: int):
        backend = _selected()[1]
        try:
            from mujoco.rendering.classic import renderer

            # The renderer wraps the class it finds so that it alone frees the context;
            # give the real class the same wrapping (a private helper: used if present).
            owned = getattr(renderer, "_owned_gl_context_cls", lambda c: c)(backend)
        except ImportError:  # pragma: no cover - a MuJoCo without the classic renderer
            owned = backend
        return owned(width, height)


def _library_found(library: str) -> bool:
    return ctypes.util.find_library(library) is not None


def available_backends() -> list[str]:
    """Return the off-screen backends whose library this machine has, best first."""
    if sys.platform.startswith("linux"):
        return [name for name, library, _ in _LINUX if _library_found(library)]
    return list(_NATIVE.get(sys.platform, {}))


def missing_backend_message() -> str:
    """One line telling the user how to get an off-screen GL backend."""
    return (
        "no off-screen OpenGL backend found: install EGL (Debian/Ubuntu: "
        "'apt install libegl1 libgl1-mesa-dri') or OSMesa ('apt install libosmesa6'), "
        "or set MUJOCO_GL"
    )


def _available_words() -> str:
    found = available_backends()
    if not found:
        return "none is available on this machine (" + missing_backend_message() + ")"
    return ("available on this machine: " + ", ".join(found)
            + "; set MUJOCO_GL to one of them, or unset it to choose automatically")


def _modules() -> dict[str, str]:
    if sys.platform.startswith("linux"):
        return {name: module for name, _, module in _LINUX} | _WINDOWED
    return dict(_NATIVE.get(sys.platform, {"glfw": "mujoco.glfw"}))


def _resolve() -> tuple[str, type]:
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    if wanted in _chosen:
        return _chosen[wanted]
    modules = _modules()
    if wanted in _OFF:
        raise RenderingUnavailable(f"MUJOCO_GL={wanted} turns rendering off; "
                                   + _available_words())
    if wanted in _DEFAULT:
        found = available_backends()
        if not found:
            raise RenderingUnavailable(missing_backend_message())
        name = found[0]
    elif wanted in modules:
        name = wanted
    else:
        raise RenderingUnavailable(f"MUJOCO_GL={wanted} is not an OpenGL backend MuJoCo "
                                   f"knows ({', '.join(modules)}); " + _available_words())
    libraries = {backend: library for backend, library, _ in _LINUX}
    if sys.platform.startswith("linux") and name in libraries \
            and not _library_found(libraries[name]):
        raise RenderingUnavailable(f"MUJOCO_GL={name}: the {libraries[name]} library is not "
                                   "on this machine; " + _available_words())
    try:
        backend = importlib.import_module(modules[name]).GLContext
    except Exception as error:  # PyOpenGL fails with assorted types (AttributeError, ...)
        detail = " ".join(str(error).split()) or type(error).__name__
        raise RenderingUnavailable(f"MUJOCO_GL={name}: cannot load that backend ({detail}); "
                                   + _available_words()) from None
    _chosen[wanted] = (name, backend)
    return name, backend


def _selected() -> tuple[str, type]:
    """The backend MuJoCo's renderer will use: its own choice, or ours in its GL slot."""
    import_mujoco()
    from mujoco.rendering.classic import gl_context

    current = getattr(gl_context, "GLContext", None)
    if current is not None and current is not _DeferredContext:
        return os.environ.get("MUJOCO_GL", "") or "default", current
    name, backend = _resolve()
    gl_context.GLContext = backend
    return name, backend


def backend_class() -> type:
    """Return the GL context class of the backend ``MUJOCO_GL`` asks for (or the best found).

    The class then takes the stand-in's place in MuJoCo's GL slot.

    Returns
    -------
    type
        MuJoCo's ``GLContext`` class of that backend.

    Raises
    ------
    RenderingUnavailable
        If ``MUJOCO_GL`` turns GL off, names no backend MuJoCo knows, names one whose
        library cannot be loaded, or is unset and no backend is found. The one-line
        message names the backends that are available.
    """
    return _selected()[1]


def check_rendering() -> str:
    """Make and free one small GL context; return the backend's name.

    A command calls this before its work when it will render, so that a machine that
    cannot render refuses at once rather than after the simulation.

    Returns
    -------
    str
        The backend (``"egl"``, ...).

    Raises
    ------
    RenderingUnavailable
        If no backend can be loaded or the context cannot be made.
    """
    name, backend = _selected()
    if name in _checked:
        return name
    try:
        context = backend(16, 16)
    except Exception as error:  # context creation fails with assorted types
        detail = " ".join(str(error).split()) or type(error).__name__
        raise RenderingUnavailable(f"MUJOCO_GL={name}: cannot create an OpenGL context "
                                   f"({detail}); " + _available_words()) from None
    with contextlib.suppress(Exception):
        context.free()
    _checked.add(name)
    return name
