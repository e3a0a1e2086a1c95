"""PSO checkpoints: the file that keeps a swarm between iterations, and its settings.

A checkpoint is an ``.npz`` archive (docs/file-formats.md, "PSO checkpoints"): a JSON
``header`` entry (format, version, the run's settings, iteration and evaluation
counts, the best cost and the generator's state) and one array per part of the swarm.
It is written atomically after every iteration, so a reader finds the last finished
iteration or the one before, never a mixture, and one process at a time may use it
(:func:`checkpoint_lock`). Everything read back is checked (:func:`load_checkpoint`).
"""

from __future__ import annotations

import contextlib
import json
import pathlib
import zipfile
from collections.abc import Iterator
from typing import Any

import numpy as np

from flexjoint_mj.atomic import atomic_write, remove_stale_temporaries
from flexjoint_mj.locks import FileLock
from flexjoint_mj.pso.state import Swarm

__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "CheckpointError", "run_settings",
           "save_checkpoint", "load_checkpoint", "checkpoint_lock"]

CHECKPOINT_FORMAT = "flexjoint_mj.pso checkpoint"
CHECKPOINT_VERSION = 1


def run_settings(lower, upper, particles, c1, c2, seed, metadata) -> dict:
    """Return the settings a checkpoint records and a resume must match.

    Parameters
    ----------
    lower, upper : ndarray, shape (dims,)
        The box.
    particles : int
        Swarm size.
    c1, c2 : float
        Acceleration coefficients.
    seed : int
        Seed of the run's generator.
    metadata : JSON-ready data or None
        The caller's description of the problem.

    Returns
    -------
    dict
        ``particles, dims, c1, c2, seed, lower, upper, metadata``, plain JSON.
    """
    return {"particles": particles, "dims": int(lower.size), "c1": float(c1),
            "c2": float(c2), "seed": seed, "lower": lower.tolist(), "upper": upper.tolist(),
            "metadata": _plain_json("metadata", metadata)}


def _plain_json(name: str, value):
    # Stored in the checkpoint's JSON header and compared after a round trip, so it
    # must survive one unchanged (tuples become lists, which is what is compared).
    if value is None:
        return None
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be plain JSON data (dicts, lists, strings, finite "
                         f"numbers): {error}") from None


def _differences(saved: dict, settings: dict) -> list[str]:
    differing = []
    for name, now in settings.items():
        before = saved.get(name)
        if before == now:
            continue
        if name == "metadata" and isinstance(before, dict) and isinstance(now, dict):
            differing += [f"{key} {before.get(key)!r} there, {now.get(key)!r} now"
                          for key in sorted(set(before) | set(now))
                          if before.get(key) != now.get(key)]
        else:
            differing.append(f"{name} {before!r} there, {now!r} now")
    return differing


def save_checkpoint(path: pathlib.Path, settings: dict, swarm: Swarm,
                    rng: np.random.Generator) -> None:
    """Write the swarm, its generator and its settings to ``path``, atomically.

    Parameters
    ----------
    path : pathlib.Path
        The checkpoint file (``.npz``).
    settings : dict
        :func:`run_settings` of the run.
    swarm : Swarm
        The state after the last finished iteration.
    rng : numpy.random.Generator
        The run's generator, in the state the next iteration starts from.
    """
    header = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "settings": settings,
        "iteration": swarm.iteration,
        "evaluations": swarm.evaluations,
        "gbest_cost": swarm.gbest_cost,
        "rng_state": rng.bit_generator.state,
    }
    with atomic_write(path, "wb") as handle:
        np.savez(
            handle,
            header=np.array(json.dumps(header)),
            positions=swarm.positions,
            velocities=swarm.velocities,
            pbest_x=swarm.pbest_x,
            pbest_cost=swarm.pbest_cost,
            gbest_x=swarm.gbest_x,
            history=np.array(swarm.history, dtype=float),
        )


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed; the message names the file and the fault."""


def _damaged(path: pathlib.Path, fault: str) -> CheckpointError:
    return CheckpointError(f"PSO checkpoint {path}: {fault}; delete it to start afresh")


def _read_archive(path: pathlib.Path) -> dict[str, np.ndarray]:
    """Every array of the file, or the reason why it is not a readable ``.npz``."""
    try:
        with open(path, "rb") as handle:
            start = handle.read(8)
    except OSError as error:
        raise _damaged(path, f"cannot be read ({error.strerror or error})") from None
    if not start:
        raise _damaged(path, "is empty (0 bytes)")
    if not start.startswith(b"PK\x03\x04"):
        if start.lstrip()[:1] in (b"{", b"["):
            what = "is a JSON file, not a PSO checkpoint (an .npz archive)"
        elif start.startswith(b"\x93NUMPY"):
            what = "is a single NumPy array (.npy), not a PSO checkpoint (an .npz archive)"
        else:
            what = "is not a PSO checkpoint: not an .npz archive"
        raise _damaged(path, what)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise _damaged(path, f"is truncated or damaged ({detail})") from None


def _read_header(path: pathlib.Path, arrays: dict[str, np.ndarray]) -> dict:
    entry = arrays.pop("header", None)
    if entry is None or entry.shape != () or entry.dtype.kind != "U":
        raise _damaged(path, "is an .npz archive without this package's header: not a PSO "
                             "checkpoint")
    try:
        header = json.loads(str(entry))
    except ValueError as error:
        raise _damaged(path, f"has a header that is not JSON ({error})") from None
    if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
        found = header.get("format") if isinstance(header, dict) else None
        raise _damaged(path, f"is not a PSO checkpoint (format {found!r}, expected "
                             f"{CHECKPOINT_FORMAT!r})")
    if header.get("version") != CHECKPOINT_VERSION:
        raise _damaged(path, f"has format version {header.get('version')!r}; this version of "
                             f"the package reads version {CHECKPOINT_VERSION}")
    return header


def _count(header: dict, name: str) -> int:
    value = header.get(name)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise CheckpointError(f"its {name} is {value!r}, not a whole number >= 1")
    return value


def _swarm(header: dict, arrays: dict[str, np.ndarray], settings: dict) -> Swarm:
    """The swarm the file holds, every part checked; ``CheckpointError`` says what is wrong."""
    particles, dims = settings["particles"], settings["dims"]
    iteration = _count(header, "iteration")
    evaluations = _count(header, "evaluations")
    if evaluations != iteration * particles:
        raise CheckpointError(f"it counts {evaluations} evaluations for {iteration} iterations "
                              f"of {particles} particles")
    shapes = {"positions": (particles, dims), "velocities": (particles, dims),
              "pbest_x": (particles, dims), "pbest_cost": (particles,), "gbest_x": (dims,),
              "history": (iteration,)}
    missing = [name for name in shapes if name not in arrays]
    if missing:
        raise CheckpointError(f"is incomplete or damaged: it lacks {', '.join(missing)}")
    for name, shape in shapes.items():
        array = arrays[name]
        if array.dtype != np.float64 or array.shape != shape:
            raise CheckpointError(f"{name} is {array.dtype} of shape {array.shape}, expected "
                                  f"float64 of shape {shape}")
    lower, upper = np.array(settings["lower"]), np.array(settings["upper"])
    for name in ("positions", "velocities", "pbest_x", "gbest_x"):
        if not np.all(np.isfinite(arrays[name])):
            raise CheckpointError(f"{name} holds values that are not finite")
    for name in ("positions", "pbest_x", "gbest_x"):
        if np.any(arrays[name] < lower) or np.any(arrays[name] > upper):
            raise CheckpointError(f"{name} leaves the search box")
    gbest_cost = header.get("gbest_cost")
    if isinstance(gbest_cost, bool) or not isinstance(gbest_cost, (int, float)):
        raise CheckpointError(f"its best cost is {gbest_cost!r}, not a number")
    # Failed costs are +inf (never NaN or -inf), and the best cost is the least
    # personal best and the last entry of the history, which never rises.
    costs, history = arrays["pbest_cost"], arrays["history"]
    for name, values in (("pbest_cost", costs), ("history", history)):
        if np.any(np.isnan(values)) or np.any(values == -np.inf):
            raise CheckpointError(f"{name} holds NaN or -inf")
    if not (float(np.min(costs)) == gbest_cost == float(history[-1])):
        raise CheckpointError(f"its best cost {gbest_cost!r} is not the least personal best "
                              f"({float(np.min(costs))!r}) and the last of its history")
    if np.any(np.diff(history) > 0):
        raise CheckpointError("its history of best costs rises")
    return Swarm(positions=arrays["positions"], velocities=arrays["velocities"],
                 pbest_x=arrays["pbest_x"], pbest_cost=costs, gbest_x=arrays["gbest_x"],
                 gbest_cost=float(gbest_cost), iteration=iteration, evaluations=evaluations,
                 history=[float(v) for v in history])


def load_checkpoint(path: pathlib.Path, settings: dict, rng: np.random.Generator) -> Swarm:
    """Return the swarm kept in ``path`` and put ``rng`` in the state it was saved in.

    Every part is checked before it is used: a file that is empty, truncated, of
    another format, of the wrong shapes, or holding values a swarm cannot have, is
    refused with one line naming the file and the fault and saying that deleting it
    starts afresh.

    Parameters
    ----------
    path : pathlib.Path
        The checkpoint file.
    settings : dict
        :func:`run_settings` of the run resuming it; the saved ones must be equal.
    rng : numpy.random.Generator
        The run's generator; its state is replaced by the saved one.

    Returns
    -------
    Swarm

    Raises
    ------
    CheckpointError
        A ``ValueError``: if the file is not a sound checkpoint of this format, or was
        written with other settings.
    """
    arrays = _read_archive(path)
    header = _read_header(path, arrays)
    saved = header.get("settings")
    differing = _differences(saved if isinstance(saved, dict) else {}, settings)
    if differing:
        raise CheckpointError(
            f"PSO checkpoint {path} was written with other settings ({'; '.join(differing)}); "
            "resume with the same settings, or delete it (or choose another checkpoint "
            "path) to start afresh")
    try:
        swarm = _swarm(header, arrays, settings)
    except CheckpointError as error:
        raise _damaged(path, str(error)) from None
    state: Any = header.get("rng_state")
    try:
        probe = np.random.default_rng()
        probe.bit_generator.state = state
    except (TypeError, ValueError, KeyError, AttributeError) as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise _damaged(path, f"has an invalid random-generator state ({detail})") from None
    rng.bit_generator.state = state
    return swarm


@contextlib.contextmanager
def checkpoint_lock(path: pathlib.Path) -> Iterator[None]:
    """Hold the lock of a checkpoint for the block; refuse if another process holds it.

    Temporary files that killed processes left beside it are removed.

    Parameters
    ----------
    path : pathlib.Path
        The checkpoint file; its folder must exist.

    Raises
    ------
    ValueError
        If another running process holds the lock, or the folder is not writable.
    """
    lock = FileLock(path, "PSO checkpoint")
    try:
        lock.acquire()
    except OSError as error:
        raise ValueError(f"PSO checkpoint {path}: cannot write in {path.parent} "
                         f"({error.strerror or error}); choose a writable place") from None
    try:
        remove_stale_temporaries(path)
        yield
    finally:
        lock.release()
