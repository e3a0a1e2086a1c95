"""Tunings of the study: every kind, every seed, cached so that no finished swarm runs twice.

:func:`tune_all` runs the swarm (:func:`flexjoint_mj.tuning.tune_controller`) of one
procedure (the paper's MRSE, or the deployable objective with feed-forward, optionally
on plant draws: :class:`~flexjoint_mj.reproduce.settings.TuningSettings`) for each
kind of :data:`~flexjoint_mj.reproduce.settings.STUDY_KINDS` and each seed, with the
same budget for every kind. Each finished tuning is a parameter file in the
cache folder, ``<kind>-seed<N>.json`` (loadable by ``simulate --params``), whose
``"meta"`` records the settings, the best cost and the convergence history; an
unfinished one leaves its PSO checkpoint ``<kind>-seed<N>.pso.npz`` (which records
the tuning's settings), from which the next run resumes, ending bit for
bit where an uninterrupted run ends. A cached file or checkpoint made with other
settings is refused, never silently mixed in; the settings include the objective (with
its weight, nudges and draws) and the feed-forward, so one procedure's cache is never
taken for another's.

:func:`shipped_tunings` reads the shipped files of ``flexjoint_mj/data/tuned/paper/`` as
one "seed" per kind (``--quick``), run with another feed-forward under ``--feedforward``.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import pathlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from flexjoint_mj import __version__
from flexjoint_mj.controllers import TUNED_DIR, load_controller, save_controller
from flexjoint_mj.kinds.files import controller_model, with_feedforward
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.reproduce.settings import STUDY_KINDS, StudyKind, TuningSettings
from flexjoint_mj.scenarios import get_scenario

__all__ = ["Tuning", "TuningInterrupted", "tune_all", "check_cache", "shipped_tunings",
           "load_tuning", "cache_paths", "best_tuning", "ship_meta"]

COMMAND = "python -m flexjoint_mj.reproduce"


class TuningInterrupted(Exception):
    """A stop request (Ctrl-C) ended a tuning after a finished iteration; caches are intact.

    Attributes
    ----------
    kind, seed : str
        The tuning that stopped.
    iteration : int
        The last finished iteration (kept in the checkpoint).
    checkpoint : pathlib.Path
        Its path.
    """

    def __init__(self, kind: str, seed: int, iteration: int, checkpoint: pathlib.Path):
        super().__init__(f"tuning {kind} seed {seed} stopped after iteration {iteration}; "
                         f"{checkpoint} keeps it: run the same command again to resume")
        self.kind, self.seed, self.iteration, self.checkpoint = kind, seed, iteration, checkpoint


@dataclasses.dataclass(frozen=True, eq=False)
class Tuning:
    """One tuned controller of the study.

    Attributes
    ----------
    kind : StudyKind
        Which kind.
    seed : int or None
        PSO seed (None for a shipped file without one).
    controller : FuzzyController or PDController
        The tuned controller.
    cost : float
        The swarm's best cost on the twin, rad: the set-point MRSE for the paper's
        objective, MRSE plus weighted voltage variation (worst over the plant and its
        nudge, averaged with any draws) for the deployable one.
    history : ndarray
        Best cost after each iteration, rad (empty when unknown).
    evaluations : int
        Closed-loop runs the swarm spent.
    wall_s : float
        Seconds the swarm took when it ran (NaN when unknown).
    source : str
        ``"tuned"`` (this run), ``"cache"`` or ``"shipped"``.
    path : pathlib.Path
        The parameter file.
    """

    kind: StudyKind
    seed: int | None
    controller: Any
    cost: float
    history: np.ndarray
    evaluations: int
    wall_s: float
    source: str
    path: pathlib.Path

    def __post_init__(self) -> None:
        history = np.array(self.history, dtype=float)
        history.setflags(write=False)
        object.__setattr__(self, "history", history)


def cache_paths(folder: pathlib.Path, kind: StudyKind, seed: int) -> dict[str, pathlib.Path]:
    """Return the paths of one tuning's files in the cache folder.

    Returns
    -------
    dict
        ``"result"`` (parameter file) and ``"checkpoint"`` (PSO state, which keeps the
        tuning's identity and refuses a resume with another).
    """
    stem = f"{kind.name}-seed{seed}"
    return {"result": folder / f"{stem}.json", "checkpoint": folder / f"{stem}.pso.npz"}


def _identity(kind: StudyKind, seed: int, settings: TuningSettings,
              plant: PlantParams = PAPER_PLANT) -> dict[str, Any]:
    """What a cached tuning must match to be reused (the plant and its integrator too)."""
    from flexjoint_mj.integration import resolve_integrator
    from flexjoint_mj.search_space import search_space

    scenario = get_scenario(settings.scenario)
    # The box too: a cached tuning from another search space is another experiment.
    space = search_space(kind.controller)
    return {"kind": kind.name, "controller": kind.controller, "options": kind.options,
            "seed": seed,
            "objective": settings.make_objective().to_dict(),
            "feedforward": settings.feedforward,
            "scenario": scenario.name, "duration_s": scenario.duration_s,
            "start": scenario.start,
            "particles": settings.particles, "iterations": settings.iterations,
            "c1": settings.c1, "c2": settings.c2,
            "plant_params": plant.to_dict(),
            "integrator": resolve_integrator("auto", plant.coulomb_eps),
            "search_space": {"lower": space.lower.tolist(), "upper": space.upper.tolist(),
                             "names": list(space.names), "ranges": space.ranges()}}


def _read_json(path: pathlib.Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"{path}: cannot read it as JSON ({error}); delete it to redo "
                         "that tuning") from None


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) else math.nan


def load_tuning(path: pathlib.Path, kind: StudyKind, *, source: str,
                expected: dict[str, Any] | None = None,
                feedforward: str | None = None) -> Tuning:
    """Return the tuning stored in a parameter file with the study's ``"meta"``.

    Parameters
    ----------
    path : pathlib.Path
        A file written by :func:`tune_all` (or a shipped one).
    kind : StudyKind
        The kind it must hold.
    source : str
        ``"cache"`` or ``"shipped"``.
    expected : dict, optional
        Settings the file's ``meta["settings"]`` must equal (cache reuse).
    feedforward : str, optional
        The reference feed-forward its controller must carry.

    Raises
    ------
    ValueError
        If the file cannot be read, holds another kind or feed-forward, or was made
        with other settings.
    """
    try:
        controller = load_controller(path)
    except ValueError as error:
        if source != "cache":
            raise
        raise ValueError(f"{error}; it is a cached tuning: delete it to redo that "
                         "tuning") from None
    meta = _read_json(path).get("meta", {})
    own = controller.options()
    if controller.kind != kind.controller or any(own.get(name) != value
                                                 for name, value in kind.options.items()):
        raise ValueError(f"{path}: holds a {controller.kind} controller, not the study's "
                         f"{kind.name}; remove it")
    if expected is not None:
        saved = meta.get("settings") if isinstance(meta, dict) else None
        if saved != expected:
            differing = sorted(k for k in expected if not isinstance(saved, dict)
                               or saved.get(k) != expected[k])
            raise ValueError(f"{path}: was tuned with other settings ({', '.join(differing)} "
                             "differ); remove it, or choose another --out folder")
        # A tuning believes in the plant it was tuned on; a file without that "model"
        # (from before controllers carried one) would believe in the paper's plant.
        if controller_model(controller).to_dict() != expected.get("plant_params"):
            raise ValueError(f"{path}: its controller's model is not the plant it was tuned "
                             "on; remove it to redo that tuning")
    # The settings name what differs; this catches a file edited after tuning.
    if feedforward is not None and controller.feedforward != feedforward:
        raise ValueError(f"{path}: its controller has feed-forward "
                         f"{controller.feedforward!r}, this procedure {feedforward!r}; remove it")
    seed = meta.get("seed")
    return Tuning(kind=kind, seed=seed if isinstance(seed, int) else None,
                  controller=controller, cost=_number(meta.get("best_cost")),
                  history=[_number(v) for v in meta.get("history", [])],
                  evaluations=int(meta.get("evaluations", 0) or 0),
                  wall_s=_number(meta.get("wall_s")), source=source, path=path)


def ship_meta(tuning: Tuning, *, seeds: int, feedforward: str | None = None) -> dict[str, Any]:
    """Return the ``"meta"`` of a shipped file: the best seed of ``seeds`` for its kind.

    ``feedforward`` is the study's ``--feedforward`` override (None: none given), which
    the recorded command repeats.
    """
    command = f"{COMMAND} --seeds {seeds}"
    if feedforward is not None:
        command += f" --feedforward {feedforward}"
    return {"command": command, "study_kind": tuning.kind.name,
            "seed": tuning.seed, "best_of_seeds": seeds, "best_cost": tuning.cost,
            "cost": "set-point MRSE on the twin, rad (eq. 22)",
            "history": tuning.history.tolist(), "evaluations": tuning.evaluations,
            "version": __version__,
            "date": datetime.date.today().isoformat()}


def check_cache(settings: TuningSettings, folder: pathlib.Path,
                kinds: tuple[StudyKind, ...] = STUDY_KINDS,
                plant: PlantParams = PAPER_PLANT) -> None:
    """Check every cached tuning and checkpoint a study would reuse, before it starts.

    So that a damaged or foreign file is refused at once, not after the tunings before
    it have run.

    Parameters
    ----------
    settings : TuningSettings
        The study's tuning settings.
    folder : pathlib.Path
        The cache folder (need not exist).
    kinds : tuple of StudyKind
        The kinds to be tuned.
    plant : PlantParams
        The study's nominal plant (part of a tuning's identity).

    Raises
    ------
    ValueError
        For a parameter file or a checkpoint that cannot be reused; the message names
        it and says that deleting it redoes that tuning.
    """
    from flexjoint_mj.pso.checkpoint import load_checkpoint, run_settings
    from flexjoint_mj.search_space import search_space

    if not folder.is_dir():
        return
    for seed in range(settings.seeds):
        for kind in kinds:
            paths = cache_paths(folder, kind, seed)
            identity = _identity(kind, seed, settings, plant)
            if paths["result"].exists():
                load_tuning(paths["result"], kind, source="cache", expected=identity)
            elif paths["checkpoint"].exists():
                space = search_space(kind.controller)
                saved = run_settings(np.array(space.lower, dtype=float),
                                     np.array(space.upper, dtype=float), settings.particles,
                                     settings.c1, settings.c2, seed, identity)
                load_checkpoint(paths["checkpoint"], saved, np.random.default_rng(seed))


def tune_all(settings: TuningSettings, folder: pathlib.Path, *, threads: int | None = None,
             plant: PlantParams = PAPER_PLANT, kinds: tuple[StudyKind, ...] = STUDY_KINDS,
             on_start: Callable[[StudyKind, int, str], None] | None = None,
             on_iteration: Callable[[Any], None] | None = None,
             should_stop: Callable[[], bool] | None = None,
             executor: Any = None) -> dict[str, list[Tuning]]:
    """Tune every kind for every seed, reusing finished tunings; return them by kind.

    Seeds run in the outer loop, so an interrupted study has tuned every kind about
    equally far.

    Parameters
    ----------
    settings : TuningSettings
        Swarm, seeds, objective, feed-forward and cost scenario (the same for every kind).
    folder : pathlib.Path
        The cache folder (created).
    threads : int, optional
        Twin worker threads.
    plant : PlantParams
        The nominal plant tuned on (default the paper's).
    kinds : tuple of StudyKind
        Kinds to tune (default all of the study's).
    on_start : callable, optional
        ``on_start(kind, seed, how)`` before each tuning, ``how`` being ``"cache"``,
        ``"resume"`` or ``"new"``.
    on_iteration : callable, optional
        Receives each :class:`flexjoint_mj.pso.PSOIteration`.
    should_stop : callable, optional
        Polled after every iteration; True stops the swarm there (its checkpoint is
        kept) and raises :class:`TuningInterrupted`.
    executor : executor, optional
        Where each swarm iteration's particles run (:mod:`flexjoint_mj.cluster`, chunks
        of whole particles); default here. The tunings are the same bit for bit.

    Returns
    -------
    dict of str to list of Tuning
        Kind name to its tunings in seed order.
    """
    from flexjoint_mj.tuning import tune_controller

    folder.mkdir(parents=True, exist_ok=True)
    scenario = get_scenario(settings.scenario)
    tunings: dict[str, list[Tuning]] = {kind.name: [] for kind in kinds}
    for seed in range(settings.seeds):
        for kind in kinds:
            paths = cache_paths(folder, kind, seed)
            identity = _identity(kind, seed, settings, plant)
            if paths["result"].exists():
                if on_start is not None:
                    on_start(kind, seed, "cache")
                tunings[kind.name].append(load_tuning(paths["result"], kind, source="cache",
                                                      expected=identity,
                                                      feedforward=settings.feedforward))
                continue
            if on_start is not None:
                on_start(kind, seed, "resume" if paths["checkpoint"].exists() else "new")

            def callback(record) -> bool:
                if on_iteration is not None:
                    on_iteration(record)
                return bool(should_stop is not None and should_stop())

            start = time.perf_counter()
            outcome = tune_controller(
                kind.controller, scenario, particles=settings.particles,
                iterations=settings.iterations, seed=seed, c1=settings.c1, c2=settings.c2,
                objective=settings.make_objective(), feedforward=settings.feedforward,
                options=kind.options, params=plant, threads=threads,
                checkpoint=paths["checkpoint"], callback=callback, metadata=identity,
                executor=executor)
            wall_s = time.perf_counter() - start
            if outcome.pso.stopped_early:
                raise TuningInterrupted(kind.name, seed, outcome.pso.iterations,
                                        paths["checkpoint"])
            meta = {"command": COMMAND, "study_kind": kind.name, "seed": seed,
                    "settings": identity, "best_cost": float(outcome.pso.fun),
                    "history": [float(v) for v in outcome.pso.history],
                    "evaluations": outcome.pso.evaluations, "wall_s": wall_s,
                    "version": __version__,
                    "date": datetime.datetime.now().isoformat(timespec="seconds")}
            save_controller(outcome.controller, paths["result"], meta=meta)
            tunings[kind.name].append(Tuning(
                kind=kind, seed=seed, controller=outcome.controller,
                cost=float(outcome.pso.fun), history=outcome.pso.history,
                evaluations=outcome.pso.evaluations, wall_s=wall_s, source="tuned",
                path=paths["result"]))
    return tunings


def shipped_tunings(kinds: tuple[StudyKind, ...] = STUDY_KINDS,
                    folder: pathlib.Path = TUNED_DIR / "paper",
                    feedforward: str | None = None) -> dict[str, list[Tuning]]:
    """Return the shipped tuned file of every kind as a one-seed study (``--quick``).

    Parameters
    ----------
    kinds : tuple of StudyKind
        The kinds to read (default all of the study's).
    folder : pathlib.Path
        Where the files are (default the paper procedure's shipped ones).
    feedforward : {None, "none", "flatness"}
        The feed-forward their controllers run with (``--feedforward``, as ``simulate
        --feedforward`` overrides a file's); None keeps each file's own.

    Returns
    -------
    dict of str to list of Tuning
        Kind name to its one tuning; :attr:`Tuning.path` is the file as shipped.

    Raises
    ------
    ValueError
        If a kind has no shipped file (run the full study first) or it is unreadable.
    """
    result = {}
    for kind in kinds:
        path = folder / f"{kind.name}.json"
        if not path.is_file():
            raise ValueError(f"no shipped tuning {path.name} in {folder}: --quick needs the "
                             "files of a full run (python -m flexjoint_mj.reproduce)")
        tuning = load_tuning(path, kind, source="shipped")
        if feedforward is not None:
            tuning = dataclasses.replace(
                tuning, controller=with_feedforward(tuning.controller, feedforward))
        result[kind.name] = [tuning]
    return result


def best_tuning(tunings: list[Tuning]) -> Tuning:
    """Return the tuning with the lowest swarm cost (the first of equals)."""
    if not tunings:
        raise ValueError("no tunings to choose from")
    costs = [t.cost if math.isfinite(t.cost) else math.inf for t in tunings]
    return tunings[int(np.argmin(costs))]
