"""What the reproduction study runs: its settings as frozen dataclasses.

:func:`full_settings` is the study as shipped (the paper's swarm, five seeds per kind,
200 Monte-Carlo draws); :func:`quick_settings` is the ``--quick`` run (no tuning of the
paper procedure, the shipped tuned files as a single "seed", tiny tunings of the other
procedures, a small robustness study). The kinds of controller the study tunes and
compares are listed once, in :data:`STUDY_KINDS`; the tuning procedures beside the
paper's, in :func:`second_procedures`. Each procedure has its own feed-forward (the
paper's none, the others' flatness); ``--feedforward`` overrides them all
(:attr:`StudySettings.feedforward_override`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from typing import Any

from flexjoint_mj.feedforward import check_feedforward
from flexjoint_mj.objectives import OBJECTIVES, Objective, objective
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.pso import PAPER_C1, PAPER_C2, PAPER_ITERATIONS, PAPER_PARTICLES
from flexjoint_mj.reproduce.claims import (
    PAPER_DELAYS_S,
    PAPER_TABLE5_AMPLITUDES_V,
    READINGS,
)
from flexjoint_mj.sensors import IDEAL, REALISTIC, SensorSettings

__all__ = ["StudyKind", "STUDY_KINDS", "study_kind", "TuningSettings", "RobustnessSettings",
           "MeasurementSettings", "MEASUREMENT_PROCEDURES", "QUICK_MEASUREMENT", "Procedure",
           "PROCEDURES", "second_procedures", "StudySettings", "full_settings",
           "quick_settings", "DEFAULT_SEEDS", "ROBUST_SEEDS", "ROBUST_DRAWS",
           "ROBUST_PARTICLES", "ROBUST_ITERATIONS", "QUICK_PARTICLES", "QUICK_ITERATIONS",
           "PAPER_FEEDFORWARD", "DEPLOYABLE_FEEDFORWARD", "STUDY_FEEDFORWARD_MODES",
           "feedforward_words", "TRACKED_SCENARIOS", "study_scenario"]

TRACKED_SCENARIOS = ("setpoint", "tracking", "sine")
"""Scenarios every tuned controller runs (Simulation 3: Figs. 14-16, eq. 59)."""

DEFAULT_SEEDS = 5  # at least five PSO seeds per controller (docs/reproduction.md)

PAPER_FEEDFORWARD = "none"
"""The paper procedure's own feed-forward (Simulation 3 tunes feedback alone)."""

DEPLOYABLE_FEEDFORWARD = "flatness"
"""The own feed-forward of the procedures of :func:`second_procedures`."""

STUDY_FEEDFORWARD_MODES = ("none", "flatness")
"""The feed-forward modes a study may run with: not the planned start, since the study's
set points start 1 rad from their reference, farther than the motors can plan for
(:mod:`flexjoint_mj.start_plan`)."""


def feedforward_words(mode: str) -> str:
    """Return how a procedure's title names feed-forward ``mode`` ("no feed-forward")."""
    return "no feed-forward" if check_feedforward(mode) == "none" else "feed-forward"


@dataclasses.dataclass(frozen=True)
class StudyKind:
    """One kind of controller in the study.

    Attributes
    ----------
    name : str
        Key in tables and file stem (``flexjoint_mj/data/tuned/<name>.json``).
    controller : str
        The controller kind of the twin and the parameter files (t1, it2, pd).
    gravity_compensation : bool
        PD with the static gravity voltage of the reference.
    label : str
        Short name in figures (also picks the colour of :mod:`flexjoint_mj.plots`).
    title : str
        Name in the report.
    """

    name: str
    controller: str
    gravity_compensation: bool
    label: str
    title: str

    @property
    def options(self) -> dict[str, Any]:
        """The controller kind's options this study kind sets (none but the PD's compensation)."""
        return {"gravity_compensation": True} if self.gravity_compensation else {}

    def takes_feedforward(self, mode: str) -> bool:
        """Return whether this kind is tuned with feed-forward ``mode``.

        Every kind but the gravity-compensated PD takes either mode. That one only takes
        none: a flatness feed-forward already holds the static gravity voltage of the
        reference (on a set point it is that voltage), so compensating it too would
        apply it twice, and PD with the feed-forward is the plain PD baseline.
        """
        return check_feedforward(mode) == "none" or not self.gravity_compensation


STUDY_KINDS = (
    StudyKind("t1", "t1", False, "t1", "T1 fuzzy"),
    StudyKind("it2", "it2", False, "it2", "IT2 fuzzy"),
    StudyKind("pd", "pd", False, "pd", "PD"),
    StudyKind("pd-gravity", "pd", True, "pd+g", "PD + gravity compensation"),
)
"""The paper's two fuzzy controllers and the two linear baselines (docs/reproduction.md)."""


def study_kind(name: str) -> StudyKind:
    """Return the :class:`StudyKind` called ``name`` (``ValueError`` lists the names)."""
    for kind in STUDY_KINDS:
        if kind.name == name:
            return kind
    raise ValueError(f"unknown study kind {name!r}; known: "
                     f"{', '.join(k.name for k in STUDY_KINDS)}")


def _count(owner: str, name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{owner}.{name} = {value!r}: must be a whole number >= {low}")
    return int(value)


def _times(owner: str, name: str, values: Any, *, positive_first: bool = False) -> tuple:
    try:
        items = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} = {values!r}: give a sequence of numbers") from None
    if not items or not all(math.isfinite(v) and v >= 0.0 for v in items):
        raise ValueError(f"{owner}.{name} = {values!r}: give finite values >= 0")
    if any(b <= a for a, b in itertools.pairwise(items)):
        raise ValueError(f"{owner}.{name} = {values!r}: values must be increasing")
    if positive_first and items[0] <= 0.0:
        raise ValueError(f"{owner}.{name} = {values!r}: values must be > 0")
    return items


@dataclasses.dataclass(frozen=True)
class TuningSettings:
    """The swarm of Simulation 3, the same for every kind (docs/reproduction.md).

    Attributes
    ----------
    seeds : int
        PSO seeds per kind (seeds ``0 .. seeds - 1``).
    particles, iterations : int
        Swarm size and iterations (the paper's 150 and 100).
    c1, c2 : float
        Acceleration coefficients (the paper's 2.05 each).
    scenario : str
        Scenario whose MRSE is the cost (the paper tunes on the set point).
    objective : {"paper", "deployable"}
        What the swarm minimises (:mod:`flexjoint_mj.objectives`): the paper's MRSE, or
        MRSE plus weighted voltage variation, worst over the plant and a nudge.
    feedforward : {"none", "flatness"}
        The tuned controllers' reference feed-forward (from the nominal model).
    draws : int
        Plant draws with parameter error in the deployable cost (0: none).
    plant_error : float
        Relative spread of those draws (every constant but lengths and gear ratios).
    """

    seeds: int = DEFAULT_SEEDS
    particles: int = PAPER_PARTICLES
    iterations: int = PAPER_ITERATIONS
    c1: float = PAPER_C1
    c2: float = PAPER_C2
    scenario: str = "setpoint"
    objective: str = "paper"
    feedforward: str = "none"
    draws: int = 0
    plant_error: float = 0.2

    def __post_init__(self) -> None:
        for name in ("seeds", "particles", "iterations"):
            object.__setattr__(self, name, _count("TuningSettings", name,
                                                  getattr(self, name), 1))
        object.__setattr__(self, "draws", _count("TuningSettings", "draws", self.draws, 0))
        if self.objective not in OBJECTIVES:
            raise ValueError(f"TuningSettings.objective = {self.objective!r}: choose one of "
                             f"{', '.join(OBJECTIVES)}")
        object.__setattr__(self, "feedforward", check_feedforward(self.feedforward))
        # Builds the objective once, so that a paper objective with draws fails here.
        self.make_objective()

    def make_objective(self) -> Objective:
        """Return the :class:`~flexjoint_mj.objectives.Objective` the swarm minimises."""
        if self.objective == "paper":
            return objective("paper", draws=self.draws)
        return objective("deployable", draws=self.draws, plant_error=self.plant_error)

    @property
    def evaluations(self) -> int:
        """Closed-loop runs per tuning (the budget of every kind)."""
        return self.particles * self.iterations

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class RobustnessSettings:
    """The robustness study beyond the paper (docs/reproduction.md).

    Attributes
    ----------
    draws : int
        Monte-Carlo plants.
    spread : float
        Each of m, K, R and Km (= Kb) is scaled per joint by an independent uniform
        factor in ``[1 - spread, 1 + spread]``.
    seed : int
        Seed of the draws' generator.
    amplitudes_v : tuple of float
        Pulse amplitudes of the disturbance x delay grid, V.
    delays_s : tuple of float
        Feedback delays of the grid, s.
    mujoco_checks : int
        Draws re-run per kind on :class:`~flexjoint_mj.plant.MujocoPlant`.
    """

    draws: int = 200
    spread: float = 0.2
    seed: int = 20240601
    amplitudes_v: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 8.0)
    delays_s: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.3)
    mujoco_checks: int = 5

    def __post_init__(self) -> None:
        owner = "RobustnessSettings"
        object.__setattr__(self, "draws", _count(owner, "draws", self.draws, 1))
        object.__setattr__(self, "seed", _count(owner, "seed", self.seed, 0))
        object.__setattr__(self, "mujoco_checks",
                           _count(owner, "mujoco_checks", self.mujoco_checks, 0))
        spread = float(self.spread)
        if not 0.0 <= spread < 1.0:
            raise ValueError(f"{owner}.spread = {self.spread!r}: a relative spread in [0, 1)")
        object.__setattr__(self, "spread", spread)
        object.__setattr__(self, "amplitudes_v", _times(owner, "amplitudes_v",
                                                        self.amplitudes_v))
        object.__setattr__(self, "delays_s", _times(owner, "delays_s", self.delays_s))
        if self.mujoco_checks > self.draws:
            raise ValueError(f"{owner}.mujoco_checks = {self.mujoco_checks}: at most the "
                             f"{self.draws} draws")

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        return dataclasses.asdict(self)


MEASUREMENT_PROCEDURES = ("paper", "deployable")
"""The tuning procedures whose seeds run through the measurement levels (both tune on
the set point, where the levels are run)."""


@dataclasses.dataclass(frozen=True)
class MeasurementSettings:
    """The measurement-uncertainty section: sensor levels of growing imperfection.

    Every tuned seed of every kind of :data:`MEASUREMENT_PROCEDURES` runs the set point
    at each level (:meth:`levels`): ``ideal`` (the exact state), the base sensors (the
    study's :attr:`StudySettings.sensors` when they are not ideal, else
    :data:`flexjoint_mj.sensors.REALISTIC`: encoder counts and the filtered speed
    difference; :meth:`StudySettings.measurement_base`) and the base with white
    angle noise of each of :attr:`noise_rad` in place of its own.

    Attributes
    ----------
    noise_rad : tuple of float
        Standard deviations of the link-angle noise, rad, increasing, > 0. The rotor
        angles get the same angle seen at the link: ``σ / r`` rotor radians
        (:meth:`levels`).
    noise_seeds : int
        Noise realisations per noisy level, seeds ``n, n + 1, ...`` from the base
        sensors' noise seed ``n`` (``--noise-seed``, default 0); a seed's value at a
        level is the mean over them, so that no verdict rests on one draw.
        Realisation ``j`` is the same standard-normal sequence at every level (scaled
        by its σ) and for every kind and tuned seed: the comparison is paired, the
        levels differ in the size of the noise alone.
    """

    noise_rad: tuple[float, ...] = (1e-4, 3e-4, 1e-3, 3e-3)
    noise_seeds: int = 3

    def __post_init__(self) -> None:
        owner = "MeasurementSettings"
        object.__setattr__(self, "noise_rad", _times(owner, "noise_rad", self.noise_rad,
                                                     positive_first=True))
        object.__setattr__(self, "noise_seeds",
                           _count(owner, "noise_seeds", self.noise_seeds, 1))

    def labels(self, base: SensorSettings = REALISTIC) -> tuple[str, ...]:
        """Return the levels' names, in order: ``ideal``, the base's name, then one per noise."""
        return ("ideal", base.name) + tuple(f"{base.name} + {s:g} rad" for s in self.noise_rad)

    def levels(self, plant: PlantParams = PAPER_PLANT, base: SensorSettings = REALISTIC
               ) -> tuple[SensorSettings, ...]:
        """Return the sensor settings of every level (first noise seed), in order.

        The rotor noise is the link noise divided by the gear ratio ``r`` (link angle
        per rotor angle), the same angle at the link; joints of different ratios take
        their geometric mean (the sensor settings hold one rotor noise).
        """
        ratio = math.sqrt(plant.r[0] * plant.r[1])
        noisy = tuple(dataclasses.replace(
            base, name=label, link_noise_rad=sigma, motor_noise_rad=sigma / ratio)
            for label, sigma in zip(self.labels(base)[2:], self.noise_rad, strict=True))
        return (IDEAL, base) + noisy

    def seeds(self, base: SensorSettings = REALISTIC) -> tuple[int, ...]:
        """Return the noise seeds of the realisations: the base's seed and the next ones."""
        return tuple(base.noise_seed + j for j in range(self.noise_seeds))

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        return dataclasses.asdict(self)


QUICK_MEASUREMENT = MeasurementSettings(noise_rad=(3e-4, 3e-3), noise_seeds=1)
"""``--quick``'s levels: ideal, realistic and two noise sizes, one realisation each."""


ROBUST_SEEDS = 3
"""Seeds per kind of the procedure tuned on plant draws (and of its budget-matched
nominal control); docs/reproduction.md sizes it to the full run's time budget."""

ROBUST_DRAWS = 4
"""Plant draws in the cost of the procedure tuned on plant draws."""

ROBUST_PARTICLES, ROBUST_ITERATIONS = 40, 40
"""The swarm of the procedure on plant draws and of its control: 1,600 particle
evaluations, of six runs each on draws (nominal, nudge, four draws). Draws make the
swarm's exact caps (``S (1 + D)`` times a particle's best) almost never bind, so every
run goes to the end: an IT2 tuning on draws at 60 x 50 measured 89 s of CPU time per
thread, 3.7 times a paper-size tuning of the paper's procedure, and the paper's swarm
would cost about nine deployable tunings; this size keeps the whole study within its
time budget with today's plant (docs/reproduction.md)."""

QUICK_PARTICLES, QUICK_ITERATIONS = 12, 6
"""The swarm of the second procedures in ``--quick`` (a check of the pipeline, not a
result: 72 particle evaluations, against the paper's 15,000)."""

PROCEDURES = ("paper", "deployable", "matched", "robust")
"""The study's tuning procedures: the paper's; the deployable one at the paper's swarm;
the deployable one at the swarm of the next, its budget-matched nominal control; and
the deployable one on plant draws."""


@dataclasses.dataclass(frozen=True)
class Procedure:
    """A tuning procedure beside the paper's, and the kinds it tunes.

    Attributes
    ----------
    name : str
        One of :data:`PROCEDURES` but ``"paper"`` (the cache's folder, the key in
        results.json).
    title : str
        Name in the report.
    kinds : tuple of str
        The study kinds it tunes (names of :data:`STUDY_KINDS`).
    tuning : TuningSettings
        Its swarm, seeds, objective and feed-forward.
    """

    name: str
    title: str
    kinds: tuple[str, ...]
    tuning: TuningSettings

    def __post_init__(self) -> None:
        if self.name not in PROCEDURES[1:]:
            raise ValueError(f"Procedure.name = {self.name!r}: choose one of "
                             f"{', '.join(PROCEDURES[1:])}")
        object.__setattr__(self, "kinds", tuple(self.kinds))
        for name in self.kinds:
            if not study_kind(name).takes_feedforward(self.tuning.feedforward):
                raise ValueError(f"Procedure {self.name!r}: {name} with feed-forward holds the "
                                 "gravity voltage twice; tune pd with flatness instead")

    def study_kinds(self) -> tuple[StudyKind, ...]:
        """Return the :class:`StudyKind` records of :attr:`kinds`."""
        return tuple(study_kind(name) for name in self.kinds)

    def to_dict(self) -> dict[str, Any]:
        """Return the procedure as a JSON-ready dict."""
        return {"name": self.name, "title": self.title, "kinds": list(self.kinds),
                "tuning": self.tuning.to_dict()}


def second_procedures(*, seeds: int = DEFAULT_SEEDS, robust_seeds: int = ROBUST_SEEDS,
                      particles: int = PAPER_PARTICLES, iterations: int = PAPER_ITERATIONS,
                      robust_particles: int = ROBUST_PARTICLES,
                      robust_iterations: int = ROBUST_ITERATIONS,
                      robust_draws: int = ROBUST_DRAWS,
                      feedforward: str = DEPLOYABLE_FEEDFORWARD) -> tuple[Procedure, ...]:
    """Return the deployable procedure, its budget-matched control and the one on plant draws.

    All tune on the set point with the deployable objective and (unless ``feedforward``
    says otherwise) flatness feed-forward, so that the paper's set-point claims can be
    judged again under them. The deployable one tunes t1, it2 and pd: a PD with flatness
    feed-forward already holds the static gravity voltage on a set point (the
    feed-forward of a constant reference is that voltage), so a gravity-compensated PD
    would be the same law; the two differ only in where the ±40 V limit acts while the
    feedback saturates (inside the controller, or on feedback plus feed-forward). The one
    on plant draws tunes t1 and it2, the kinds whose robustness the paper credits to the
    footprint of uncertainty, at a smaller swarm (its evaluations cost three times
    the deployable ones); ``matched`` tunes them with the same swarm and seeds without
    draws, so that "tuning on draws helps" is judged at equal search budget.

    Parameters
    ----------
    seeds : int
        Seeds per kind of the deployable procedure.
    robust_seeds : int
        Seeds per kind of the procedure on plant draws and of its control.
    particles, iterations : int
        The deployable procedure's swarm (default the paper's).
    robust_particles, robust_iterations : int
        The swarm of the procedure on plant draws and of its control.
    robust_draws : int
        Plant draws in the cost of the procedure on plant draws.
    feedforward : {"flatness", "none"}
        The feed-forward of all three (default their own, flatness; ``--feedforward``).
        Their kinds are the same under either mode.

    Returns
    -------
    tuple of Procedure
        ``deployable``, ``matched``, ``robust``.
    """
    deployable = TuningSettings(seeds=seeds, particles=particles, iterations=iterations,
                                objective="deployable", feedforward=feedforward)
    matched = dataclasses.replace(deployable, seeds=robust_seeds, particles=robust_particles,
                                  iterations=robust_iterations)
    robust = dataclasses.replace(matched, draws=robust_draws)
    return (Procedure("deployable", "deployable (MRSE + voltage variation, nudge, "
                      f"{feedforward_words(feedforward)})", ("t1", "it2", "pd"), deployable),
            Procedure("matched", "deployable at the swarm of the procedure on draws (its "
                      "control)", ("t1", "it2"), matched),
            Procedure("robust", f"tuned on {robust_draws} plant draws (deployable, ±"
                      f"{100 * robust.plant_error:g} % on all but geometry)", ("t1", "it2"),
                      robust))


@dataclasses.dataclass(frozen=True)
class StudySettings:
    """Everything a study run does.

    Attributes
    ----------
    quick : bool
        Use the shipped tuned files instead of tuning (``--quick``).
    tuning : TuningSettings
        The swarm (ignored when ``quick``).
    robustness : RobustnessSettings
        Monte-Carlo draws, disturbance x delay grid, MuJoCo cross-checks.
    table5_amplitudes_v : tuple of float
        Pulse amplitudes of Table 5, V.
    delays_s : tuple of float
        Feedback delays of Simulation 5, s.
    readings : tuple of str
        Presets of Simulations 1 and 2 (Table 3 read literally and as x2 = z2/k2).
    threads : int or None
        Twin worker threads (None: all).
    videos : bool
        Film T1 against IT2 (MP4) into the output folder.
    procedures : tuple of Procedure
        The procedures beside the paper's (tuned in ``--quick`` too, at a tiny swarm).
    plant : PlantParams
        The nominal plant every tuning and run simulates, the Monte-Carlo draws scale
        and the feed-forward believes in (default the paper's; ``--plant-params``).
    plant_file : str or None
        The file it came from (None: the paper's plant).
    measurement : MeasurementSettings
        The sensor levels of the measurement-uncertainty section.
    sensors : SensorSettings
        What the controllers measure (``--sensors``, ``--noise-seed``; default ideal,
        the paper's procedure). The base of the measurement section's levels
        (:meth:`measurement_base`); the tunings, and their cache identity, do not
        depend on it.
    feedforward_override : {None, "none", "flatness"}
        ``--feedforward``: the feed-forward of every procedure and every run, in place of
        each procedure's own (None, the default: each its own, :data:`PAPER_FEEDFORWARD`
        for the paper's, :data:`DEPLOYABLE_FEEDFORWARD` for the others). :attr:`tuning`
        and every one of :attr:`procedures` must carry it
        (:func:`full_settings` and :func:`quick_settings` build them so); ``--quick``
        runs the shipped files and the Table 3 presets with it too. It is part of the
        tunings' cache identity through their :attr:`TuningSettings.feedforward`.
    scenario : str or None
        ``--scenario``: a scenario (registered name or scenario file) on which every
        tuned seed also runs, beside Simulation 3's (:func:`study_scenario`); None: none.
        The tunings do not depend on it.
    """

    quick: bool = False
    tuning: TuningSettings = dataclasses.field(default_factory=TuningSettings)
    robustness: RobustnessSettings = dataclasses.field(default_factory=RobustnessSettings)
    table5_amplitudes_v: tuple[float, ...] = PAPER_TABLE5_AMPLITUDES_V
    delays_s: tuple[float, ...] = PAPER_DELAYS_S
    readings: tuple[str, ...] = READINGS
    threads: int | None = None
    videos: bool = True
    procedures: tuple[Procedure, ...] = dataclasses.field(default_factory=second_procedures)
    plant: PlantParams = PAPER_PLANT
    plant_file: str | None = None
    measurement: MeasurementSettings = dataclasses.field(default_factory=MeasurementSettings)
    sensors: SensorSettings = IDEAL
    feedforward_override: str | None = None
    scenario: str | None = None

    def __post_init__(self) -> None:
        owner = "StudySettings"
        if not isinstance(self.measurement, MeasurementSettings):
            raise ValueError(f"{owner}.measurement is a {type(self.measurement).__name__}: "
                             "give MeasurementSettings")
        if not isinstance(self.plant, PlantParams):
            raise ValueError(f"{owner}.plant is a {type(self.plant).__name__}: give PlantParams")
        if not isinstance(self.sensors, SensorSettings):
            raise ValueError(f"{owner}.sensors is a {type(self.sensors).__name__}: give "
                             "SensorSettings")
        object.__setattr__(self, "procedures", tuple(self.procedures))
        names = [p.name for p in self.procedures]
        if len(set(names)) != len(names):
            raise ValueError(f"{owner}.procedures = {names}: each procedure once")
        object.__setattr__(self, "table5_amplitudes_v",
                           _times(owner, "table5_amplitudes_v", self.table5_amplitudes_v))
        object.__setattr__(self, "delays_s", _times(owner, "delays_s", self.delays_s,
                                                    positive_first=True))
        if self.threads is not None:
            object.__setattr__(self, "threads", _count(owner, "threads", self.threads, 1))
        if tuple(self.readings) != READINGS:
            raise ValueError(f"{owner}.readings = {self.readings!r}: the claims are judged "
                             f"on exactly {READINGS}")
        mode = self.feedforward_override
        if mode is not None:
            if mode not in STUDY_FEEDFORWARD_MODES:
                raise ValueError(f"{owner}.feedforward_override = {mode!r}: choose None or "
                                 f"one of {', '.join(STUDY_FEEDFORWARD_MODES)} (the study's "
                                 "set points start 1 rad from their reference, too far for "
                                 "a planned start)")
            carried = {"the paper procedure": self.tuning.feedforward}
            carried.update((f"procedure {p.name!r}", p.tuning.feedforward)
                           for p in self.procedures)
            for who, own in carried.items():
                if own != mode:
                    raise ValueError(f"{owner}: {who} has feed-forward {own!r}, the override "
                                     f"{mode!r}; build the settings with full_settings or "
                                     f"quick_settings(feedforward={mode!r})")

    @property
    def paper_feedforward(self) -> str:
        """The feed-forward the paper procedure's controllers run with.

        The override if any, else its tuning's (``--quick``: the shipped files', none).
        """
        if self.feedforward_override is not None:
            return self.feedforward_override
        return PAPER_FEEDFORWARD if self.quick else self.tuning.feedforward

    def paper_kinds(self) -> tuple[StudyKind, ...]:
        """Return the kinds the paper procedure tunes and runs.

        Every one of :data:`STUDY_KINDS` that takes its feed-forward
        (:meth:`StudyKind.takes_feedforward`): under flatness, all but the
        gravity-compensated PD.
        """
        return tuple(k for k in STUDY_KINDS if k.takes_feedforward(self.paper_feedforward))

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        data = dataclasses.asdict(self)
        data["tuning"] = None if self.quick else self.tuning.to_dict()
        data["procedures"] = [p.to_dict() for p in self.procedures]
        data["plant"] = self.plant.to_dict()
        data["measurement"] = self.measurement.to_dict()
        data["sensors"] = self.sensors.to_dict()
        return data

    def measurement_base(self) -> SensorSettings:
        """Return the base sensors of the measurement levels (:class:`MeasurementSettings`).

        The study's :attr:`sensors` when they are not ideal (``--sensors realistic`` or a
        file), else :data:`~flexjoint_mj.sensors.REALISTIC` with their noise seed
        (``--noise-seed``).
        """
        if self.sensors.ideal:
            return REALISTIC.with_seed(self.sensors.noise_seed)
        return self.sensors


def study_scenario(name: str):
    """Return the scenario ``--scenario`` adds to Simulation 3: a name or a scenario file.

    Parameters
    ----------
    name : str
        A registered scenario's name, or a scenario file (``.json``).

    Returns
    -------
    Scenario

    Raises
    ------
    ValueError
        For an unknown name or a bad file, a scenario the study runs already (its name
        among :data:`TRACKED_SCENARIOS`), or one that drives the motors open loop (the
        study runs controllers).
    """
    from flexjoint_mj.scenario_files import resolve_scenario

    scenario = resolve_scenario(name)
    if scenario.name in TRACKED_SCENARIOS:
        raise ValueError(f"Simulation 3 runs a scenario named {scenario.name!r} already; "
                         "give another")
    if getattr(scenario, "input_voltage", None) is not None:
        raise ValueError(f"{scenario.name} drives the motors open loop; the study runs its "
                         "tuned controllers on a reference")
    return scenario


def _feedforwards(override: str | None) -> dict[str, str]:
    """Return the feed-forward of the paper procedure and of the second ones under ``override``."""
    if override is None:
        return {"paper": PAPER_FEEDFORWARD, "second": DEPLOYABLE_FEEDFORWARD}
    mode = check_feedforward(override)
    return {"paper": mode, "second": mode}


def full_settings(*, seeds: int = DEFAULT_SEEDS, threads: int | None = None,
                  plant: PlantParams = PAPER_PLANT, plant_file: str | None = None,
                  sensors: SensorSettings = IDEAL, feedforward: str | None = None,
                  scenario: str | None = None) -> StudySettings:
    """Return the full study: the paper's swarm for ``seeds`` seeds per kind, 200 draws.

    The deployable procedure gets the same ``seeds``; the one on plant draws
    :data:`ROBUST_SEEDS` (at most ``seeds``). ``plant`` (from ``plant_file``) is the
    nominal plant of every run (default the paper's); ``sensors`` what the controllers
    measure (default ideal); ``feedforward`` the override of every procedure's
    feed-forward (:attr:`StudySettings.feedforward_override`; default None, each its
    own); ``scenario`` the one added to Simulation 3 (:attr:`StudySettings.scenario`).
    """
    modes = _feedforwards(feedforward)
    return StudySettings(quick=False, tuning=TuningSettings(seeds=seeds,
                                                            feedforward=modes["paper"]),
                         threads=threads,
                         procedures=second_procedures(seeds=seeds,
                                                      robust_seeds=min(seeds, ROBUST_SEEDS),
                                                      feedforward=modes["second"]),
                         plant=plant, plant_file=plant_file, sensors=sensors,
                         feedforward_override=feedforward, scenario=scenario)


def quick_settings(*, threads: int | None = None, plant: PlantParams = PAPER_PLANT,
                   plant_file: str | None = None, sensors: SensorSettings = IDEAL,
                   feedforward: str | None = None,
                   scenario: str | None = None) -> StudySettings:
    """Return the ``--quick`` study: shipped tunings, 20 draws, a 2 x 3 grid, 1 MuJoCo run.

    The measurement section runs :data:`QUICK_MEASUREMENT` (four levels, one noise
    realisation).

    The second procedures are tuned with one seed at :data:`QUICK_PARTICLES` x
    :data:`QUICK_ITERATIONS`: a check of their pipeline, which the report says.
    ``plant`` (from ``plant_file``) is the nominal plant of every run (default the
    paper's); the shipped tunings were made on the paper's. ``sensors``: what the
    controllers measure (default ideal). ``feedforward``: the override of every
    procedure's feed-forward (default None, each its own); the shipped files, tuned
    without one, then run with it. ``scenario``: the one added to Simulation 3.
    """
    robustness = RobustnessSettings(draws=20, amplitudes_v=(0.0, 4.0),
                                    delays_s=(0.0, 0.1, 0.3), mujoco_checks=1)
    modes = _feedforwards(feedforward)
    procedures = second_procedures(seeds=1, robust_seeds=1, particles=QUICK_PARTICLES,
                                   iterations=QUICK_ITERATIONS,
                                   robust_particles=QUICK_PARTICLES,
                                   robust_iterations=QUICK_ITERATIONS,
                                   feedforward=modes["second"])
    return StudySettings(quick=True, tuning=TuningSettings(feedforward=modes["paper"]),
                         robustness=robustness, threads=threads, videos=False,
                         procedures=procedures, plant=plant, plant_file=plant_file,
                         sensors=sensors, measurement=QUICK_MEASUREMENT,
                         feedforward_override=feedforward, scenario=scenario)
