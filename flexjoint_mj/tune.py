"""``python -m flexjoint_mj.tune``: tune a controller by PSO on the twin or MuJoCo (Simulation 3).

The command only parses, validates and writes; the work is
:func:`flexjoint_mj.tuning.tune_controller` (swarm of :mod:`flexjoint_mj.pso`
over the box of :mod:`flexjoint_mj.search_space`, costs from the compiled closed
loop: on the twin, the reduced model, with ``--plant twin`` (default), or on MuJoCo's
own mechanics with ``--plant mujoco``, either rotor mount, any ``--plant-params``).
Each particle's run stops as soon as its MRSE is certain to exceed the particle's
personal best (:func:`~flexjoint_mj.tuning.tune_controller`, ``bounded``): the
swarm moves exactly as with full runs, for about half the work.
At the end the best controller, as written, runs once more on the tuning plant
(every term of the cost), and per step on :class:`~flexjoint_mj.plant.MujocoPlant`
(independent of the compiled loop), and both MRSEs are printed, so a gap between the
tuning plant and MuJoCo never goes unnoticed.

Outputs, checked before the swarm starts (suffix, writable, none the same file as
another or as the checkpoint; :class:`flexjoint_mj.outputs.OutputTransaction`) and
written only after a run that finished: ``--out`` the parameter file (``simulate
--params`` loads it), committed first and on its own so that a failure of an
optional output cannot lose a finished swarm; then ``--json`` the results and
``--plot`` the convergence curve (the paper's Fig. 13), committed together. A run
whose memory estimate (:mod:`flexjoint_mj.budget`) exceeds what the machine has is
refused before it starts. Bad input gives one line on stderr and exit status 2
before anything is written. Without ``--out`` the tuned controller is printed about
but not kept, and the command says so.

JSON keys: ``best_cost`` (the twin's MRSE of the best controller, rad),
``evaluations``, ``iterations``, ``history`` (best cost after each iteration, all of
them for a resumed run), ``wall_seconds`` (the swarm's time in this process; a resumed
run counts its own part only), ``seed``, ``resumed``, ``settings``, ``search_space``
(the box's ranges), ``best_point`` (unit box), ``best_vector`` (contract layout),
``parameters`` (the ``--out`` content), ``mujoco_check`` (``mrse_twin``, the tuning
plant's MRSE, ``mrse_mujoco``, ``relative_gap``, ``seconds``) and ``version``; the
settings hold the tuning plant (``plant``, ``rotor_mount``, ``integrator``) and every
constant of it (``plant_params``, from ``--plant-params`` or the paper's), and every
constant of the plant the tuned controller believes in (``model_params``: from
``--model-params``, else the tuning plant's), which ``--out`` writes as the parameter
file's ``"model"`` (left out for the paper's plant).

``--checkpoint FILE.npz`` keeps the swarm's state after every iteration, with the tune
settings in it, so that a resume with other settings is refused; one process at a
time may use it (a second one is refused), and a damaged one is refused in one line
that says deleting it starts afresh. Ctrl-C, SIGTERM or SIGHUP lets the iteration in
progress finish, keeps the checkpoint, and exits with status 128 + the signal's
number (130 for Ctrl-C); a second one stops at once. The same command then resumes
where it stopped and ends exactly where an uninterrupted run ends.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import pathlib
import sys
import time
from collections.abc import Sequence
from typing import Any

from flexjoint_mj import __version__
from flexjoint_mj.cli import (
    EXIT_INTERRUPTED,
    CommandError,
    OneLineParser,
    add_loop_arguments,
    add_model_argument,
    add_plant_arguments,
    add_scheduler_argument,
    add_sensor_arguments,
    check_scheduler,
    fail,
    loop_settings,
    model_from_args,
    plant_from_args,
    run_command,
    sensors_from_args,
)
from flexjoint_mj.feedforward import FEEDFORWARD_MODES
from flexjoint_mj.fuzzy.type_reduction import TYPE_REDUCERS
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain
from flexjoint_mj.jsonutil import json_number
from flexjoint_mj.objectives import DEPLOYABLE_VARIATION_WEIGHT, OBJECTIVES, ROBUST
from flexjoint_mj.observer import ObserverSettings
from flexjoint_mj.pso import PAPER_C1, PAPER_C2, PAPER_ITERATIONS, PAPER_PARTICLES
from flexjoint_mj.sensors import IDEAL, SensorSettings

__all__ = ["main", "build_parser", "TuneSettings"]

PROG = "python -m flexjoint_mj.tune"
# A twin/MuJoCo MRSE gap above this is reported as a warning (docs/controllers.md: 1 %).
GAP_WARNING = 0.01

# Settings that must agree between a checkpoint and the command resuming it; the
# number of iterations may grow and the thread count does not change the result.
_RESUME_KEYS = ("controller", "scenario", "duration_s", "start", "disturbance_v", "delay_s",
                "particles", "seed", "c1", "c2", "type_reduction", "gravity_compensation",
                "objective", "feedforward", "plants", "plant_error", "robust", "weights",
                "plant", "rotor_mount", "integrator", "plant_params", "sensors", "observer")


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """What a tune run was asked to do (recorded in ``--json`` and beside checkpoints).

    Attributes
    ----------
    controller : str
        Controller kind (``"t1"``, ``"it2"``, ``"pd"``, a plug-in's).
    scenario : str
        Scenario name, or the names joined by commas for several.
    duration_s : float
        Run length, s.
    start : str
        How the arm starts (``"rest"`` or ``"holding"``).
    disturbance_v : float
        Pulse amplitude, V (0: none).
    delay_s : float
        Measurement delay, s.
    particles, iterations, seed : int
        Swarm size, iterations and seed.
    c1, c2 : float
        PSO acceleration coefficients.
    type_reduction : str or None
        IT2 reducer (None for kinds without that option).
    gravity_compensation : bool or None
        PD gravity feed-forward (None for kinds without that option).
    threads : int or None
        Twin worker threads (None: all).
    objective : str
        ``"paper"`` (MRSE) or ``"deployable"`` (:mod:`flexjoint_mj.objectives`).
    feedforward : str
        The tuned controller's reference feed-forward, ``"none"`` or ``"flatness"``.
    plants : int
        Plant draws with parameter error in the deployable cost (0: none).
    plant_error : float
        Relative spread of those draws.
    robust : str
        How the draws enter a scenario's cost, ``"worst"`` or ``"mean"``.
    weights : tuple of float or None
        Weight of each scenario in the cost (None: equal weights, the mean).
    variation_weight : float or None
        ``w`` of the deployable cost, rad/V (the command records the value it used;
        None: the objective's default, and always with the paper's objective, which
        has none).
    scheduler : str or None
        Where the swarm's batches ran: None (this process), ``"local"`` or a Dask
        scheduler's address; the result is the same wherever.
    plant : str
        Where the swarm runs: ``"twin"`` (the reduced model) or ``"mujoco"``.
    rotor_mount : str
        Where rotor 2 sits (``"base"``, or ``"link"`` on MuJoCo).
    integrator : str
        The plant's integrator (``"ark"``: the adaptive scheme; ``"rk4"``).
    plant_params : dict
        Every constant of the nominal plant (:meth:`PlantParams.to_dict`).
    plant_file : str or None
        The ``--plant-params`` file it came from (None: the paper's plant).
    model_params : dict or None
        Every constant of the plant the tuned controller believes in
        (:meth:`PlantParams.to_dict`): ``--model-params``, else the nominal plant
        (``plant_params``); ``--out`` writes it as the file's ``"model"``. None: the
        nominal plant.
    model_file : str or None
        The ``--model-params`` file it came from (None: the nominal plant's).
    sensors : SensorSettings
        What the controllers measure in the swarm's runs and in the MuJoCo re-check
        (``--sensors``, ``--noise-seed``; recorded as its ``to_dict()``).
    integral_gain : tuple of float
        The tuned controller's integral gains, V/(rad·s), held fixed in the swarm
        (``--integral-gain``; ``(0, 0)``: none).
    observer : dict or None
        The tuned controller's observer settings (``--observer``), as its parameter
        file writes them; None for none (the LQR kind's default then applies to it).
    """

    controller: str
    scenario: str
    duration_s: float
    start: str
    disturbance_v: float
    delay_s: float
    particles: int
    iterations: int
    seed: int
    c1: float
    c2: float
    type_reduction: str | None
    gravity_compensation: bool | None
    threads: int | None
    objective: str
    feedforward: str
    plants: int
    plant_error: float
    robust: str = "worst"
    weights: tuple[float, ...] | None = None
    variation_weight: float | None = None
    scheduler: str | None = None
    plant: str = "twin"
    rotor_mount: str = "base"
    integrator: str = "ark"
    plant_params: dict | None = None
    plant_file: str | None = None
    model_params: dict | None = None
    model_file: str | None = None
    sensors: SensorSettings = IDEAL
    integral_gain: tuple[float, float] = NO_INTEGRAL
    observer: dict | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        values = dataclasses.asdict(self)
        values["weights"] = None if self.weights is None else list(self.weights)
        values["integral_gain"] = list(self.integral_gain)
        return values

    def model(self):
        """Return the plant the tuned controller believes in (:class:`PlantParams`)."""
        from flexjoint_mj.params import PAPER_PLANT, PlantParams

        values = self.model_params if self.model_params is not None else self.plant_params
        return PAPER_PLANT if values is None else PlantParams.from_dict(values)

    def options(self) -> dict[str, Any]:
        """Return the kind's options these settings set (those that are not None)."""
        values = {"type_reduction": self.type_reduction,
                  "gravity_compensation": self.gravity_compensation}
        return {name: value for name, value in values.items() if value is not None}


def build_parser() -> OneLineParser:
    """Return the argument parser of the ``tune`` command."""
    from flexjoint_mj.kinds.registry import kind_names

    parser = OneLineParser(
        prog=PROG,
        description=(
            "Tune a voltage controller (T1 or IT2 fuzzy, PD, or a plug-in kind) of the "
            "two-link flexible-joint robot by particle swarm optimisation on the batched "
            "analytic twin or on MuJoCo itself (--plant), for the paper's arm or one of "
            "--plant-params, then re-check the best one per step on the MuJoCo plant."
        ),
    )
    parser.add_argument("--controller", choices=kind_names(), required=True,
                        help="controller kind to tune (pd: the linear baseline)")
    add_loop_arguments(parser, default_scenario="setpoint", several=True)
    parser.add_argument("--plant", choices=("twin", "mujoco"), default="twin",
                        help="where the swarm runs: the twin, the reduced model compiled "
                             "(default), or MuJoCo's own mechanics in the same compiled loop")
    add_plant_arguments(parser)
    add_model_argument(parser)
    add_sensor_arguments(parser)
    parser.add_argument("--objective", choices=OBJECTIVES, default="deployable",
                        help="what the swarm minimises: the paper's MRSE, or (default) the "
                             "MRSE plus the weighted voltage variation, worst over the plant "
                             "and a physically identical nudge of it")
    parser.add_argument("--feedforward", choices=FEEDFORWARD_MODES, default=None,
                        help="reference feed-forward of the tuned controller (default: "
                             "flatness with the deployable objective, none with the "
                             "paper's; flatness+start adds a planned start from the "
                             "scenario's initial state onto the reference, +adaptive the "
                             "motors' voltage equations identified online)")
    parser.add_argument("--plants", metavar="N", type=int, default=0,
                        help="deployable objective: also run N plant draws with "
                             "parameter error (default 0)")
    parser.add_argument("--robust", choices=ROBUST, default=None,
                        help="how the draws enter a scenario's cost: the worst over every "
                             "plant (default), or the mean of the draws with the worst of "
                             "the nominal plant and its nudge")
    parser.add_argument("--weights", metavar="W[,W...]", default=None,
                        help="deployable objective: weight of each --scenario in the cost "
                             "(default equal weights, the mean)")
    parser.add_argument("--variation-weight", metavar="RAD_PER_V", type=float, default=None,
                        help="deployable objective: weight w of the voltages' total "
                             "variation in the cost, rad/V (default "
                             f"{DEPLOYABLE_VARIATION_WEIGHT:g}: 300 V per motor in 10 s "
                             "costs as much as 1.2e-3 rad of mean error)")
    parser.add_argument("--integral-gain", metavar="K1,K2", default=None,
                        help="integral action on each joint's error, V/(rad·s), held "
                             "fixed while the swarm tunes the rest (default none)")
    parser.add_argument("--observer", metavar="default|FILE.json", default=None,
                        help="observer-based feedback of the tuned controller: the default "
                             "settings or a JSON object of them (flexjoint_mj.observer); the "
                             "law then acts on the observed error and the estimated "
                             "disturbances are cancelled (default none; the lqr kind always "
                             "has one)")
    parser.add_argument("--plant-error", metavar="FRACTION", type=float, default=0.2,
                        help="relative error of those draws, factors uniform in "
                             "[1 - F, 1 + F] on every constant but lengths and gear ratios "
                             "(default 0.2)")
    parser.add_argument("--particles", metavar="N", type=int, default=PAPER_PARTICLES,
                        help=f"swarm size (default {PAPER_PARTICLES}, Simulation 3)")
    parser.add_argument("--iterations", metavar="N", type=int, default=PAPER_ITERATIONS,
                        help=f"iterations (default {PAPER_ITERATIONS}, Simulation 3)")
    parser.add_argument("--seed", metavar="N", type=int, default=0,
                        help="seed of the swarm (default 0); the same seed, the same result")
    parser.add_argument("--out", metavar="FILE", type=pathlib.Path,
                        help="write the tuned controller as a parameter file (.json)")
    parser.add_argument("--checkpoint", metavar="FILE", type=pathlib.Path,
                        help="keep the swarm's state after every iteration; an existing "
                             "checkpoint is resumed")
    parser.add_argument("--json", metavar="FILE", type=pathlib.Path,
                        help="write the results as JSON")
    parser.add_argument("--plot", metavar="FILE.png", type=pathlib.Path,
                        help="write the convergence plot (best MRSE per iteration, Fig. 13)")
    parser.add_argument("--type-reduction", choices=TYPE_REDUCERS, default=None,
                        help="IT2 type reducer of the tuned controller (default km); the "
                             "swarm evaluates km, ekm and eiasc as exact, the same numbers "
                             "without iterating")
    parser.add_argument("--gravity-compensation", action="store_true",
                        help="pd only: add the static gravity voltage of the reference")
    parser.add_argument("--threads", metavar="N", type=int, default=None,
                        help="worker threads of the twin (default: all cores)")
    add_scheduler_argument(parser)
    parser.add_argument("--version", action="version", version=f"flexjoint_mj {__version__}")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (0 ok, 2 bad input, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_command(lambda: _main(args), parser.prog)


def _settings(args) -> tuple[TuneSettings, Any]:
    loop = loop_settings(args)
    check_scheduler(args)
    for flag, value, low in (("--particles", args.particles, 1),
                             ("--iterations", args.iterations, 1), ("--seed", args.seed, 0)):
        if value < low:
            raise CommandError(f"{flag} {value}: must be a whole number >= {low}")
    if args.threads is not None:
        import numba

        available = numba.config.NUMBA_NUM_THREADS
        if not 1 <= args.threads <= available:
            raise CommandError(f"--threads {args.threads}: give 1 to {available}")
    from flexjoint_mj.kinds.registry import get_kind

    kind = args.controller
    options = get_kind(kind).options
    if args.type_reduction is not None and "type_reduction" not in options:
        raise CommandError(f"--type-reduction applies to controllers with a type reducer "
                           f"(it2), not --controller {kind}")
    if args.gravity_compensation and "gravity_compensation" not in options:
        raise CommandError(f"--gravity-compensation applies to controllers with gravity "
                           f"compensation (pd), not --controller {kind}")
    if args.plants < 0:
        raise CommandError(f"--plants {args.plants}: give a whole number >= 0")
    if not 0.0 <= args.plant_error < 1.0:
        raise CommandError(f"--plant-error {args.plant_error}: a relative error in [0, 1)")
    if args.objective == "paper" and args.plants:
        raise CommandError("--plants needs --objective deployable (the paper's cost is the "
                           "MRSE on the nominal plant)")
    if args.robust is not None and not args.plants:
        raise CommandError(f"--robust {args.robust} says how plant draws enter the cost: "
                           f"give --plants N too")
    weights = _weights(args.weights, loop.scenarios, args.objective)
    variation_weight = _variation_weight(args.variation_weight, args.objective)
    integral_gain = _integral_gain(args.integral_gain)
    feedforward = args.feedforward or ("flatness" if args.objective == "deployable" else "none")
    if args.rotor_mount != "base" and args.plant == "twin":
        raise CommandError(f"--rotor-mount {args.rotor_mount} (rotor 2 on link 1) is a MuJoCo "
                           "model; the twin is the reduced model with both rotors on the base: "
                           "tune on MuJoCo with --plant mujoco")
    params = plant_from_args(args)
    # The tuned controller believes in the plant it is tuned for unless told otherwise.
    model = model_from_args(args) or params
    sensors = sensors_from_args(args)
    from flexjoint_mj.integration import resolve_integrator

    settings = TuneSettings(
        controller=kind, scenario=",".join(s.name for s in loop.scenarios),
        duration_s=loop.scenario.duration_s, start=loop.scenario.start,
        disturbance_v=float(args.disturbance), delay_s=loop.delay_s,
        particles=args.particles, iterations=args.iterations, seed=args.seed,
        c1=PAPER_C1, c2=PAPER_C2,
        type_reduction=((args.type_reduction or options["type_reduction"])
                        if "type_reduction" in options else None),
        gravity_compensation=(bool(args.gravity_compensation)
                              if "gravity_compensation" in options else None),
        threads=args.threads, objective=args.objective, feedforward=feedforward,
        plants=args.plants, plant_error=float(args.plant_error),
        robust=args.robust or "worst", weights=weights, variation_weight=variation_weight,
        scheduler=args.scheduler,
        plant=args.plant, rotor_mount=args.rotor_mount,
        integrator=resolve_integrator("auto", params.coulomb_eps),
        plant_params=params.to_dict(),
        plant_file=None if args.plant_params is None else str(args.plant_params),
        model_params=model.to_dict(),
        model_file=None if args.model_params is None else str(args.model_params),
        sensors=sensors, integral_gain=integral_gain,
        observer=_observer(args.observer),
    )
    return settings, loop, params


def _observer(text: str | None) -> dict | None:
    """``--observer default|FILE.json``: the observer's settings as a file writes them."""
    if text is None:
        return None
    if text == "default":
        return ObserverSettings().to_dict()
    try:
        data = json.loads(pathlib.Path(text).read_text())
    except (OSError, ValueError) as error:
        raise CommandError(f"--observer {text}: cannot read a JSON object ({error})") from None
    try:
        return ObserverSettings.from_dict(data, where=f"--observer {text}").to_dict()
    except ValueError as error:
        raise CommandError(str(error)) from None


def _integral_gain(text: str | None) -> tuple[float, float]:
    """``--integral-gain K1,K2``: two finite gains >= 0, V/(rad·s)."""
    if text is None:
        return NO_INTEGRAL
    try:
        return check_integral_gain([float(v) for v in text.split(",")], "--integral-gain")
    except ValueError:
        raise CommandError(f"--integral-gain {text}: give two finite gains >= 0 as K1,K2, "
                           "V/(rad·s)") from None


def _variation_weight(value: float | None, objective_name: str) -> float | None:
    """``--variation-weight``: finite and >= 0, deployable objective only."""
    if objective_name != "deployable":
        if value is not None:
            raise CommandError("--variation-weight needs --objective deployable (the paper's "
                               "cost is the MRSE alone)")
        return None
    if value is None:
        return DEPLOYABLE_VARIATION_WEIGHT
    if not (math.isfinite(value) and value >= 0.0):
        raise CommandError(f"--variation-weight {value}: give a weight >= 0 rad/V")
    return float(value)


def _weights(text: str | None, scenarios, objective_name: str) -> tuple[float, ...] | None:
    """``--weights``: one number > 0 per scenario, deployable objective only."""
    if text is None:
        return None
    if objective_name == "paper":
        raise CommandError("--weights needs --objective deployable (the paper's cost is the "
                           "MRSE of its scenarios, equally weighted)")
    try:
        weights = tuple(float(item) for item in text.split(","))
    except ValueError:
        raise CommandError(f"--weights {text}: give numbers separated by commas, "
                           f"e.g. 1,0.1") from None
    if len(weights) != len(scenarios):
        raise CommandError(f"--weights {text}: {len(weights)} weights for "
                           f"{len(scenarios)} scenarios ({', '.join(s.name for s in scenarios)})")
    if not all(math.isfinite(w) and w > 0.0 for w in weights):
        raise CommandError(f"--weights {text}: every weight must be a number > 0")
    return weights


def _check_checkpoint(args) -> None:
    """The checkpoint is read and written by the swarm itself: check it like an output."""
    from flexjoint_mj.outputs import prepare_folder, same_file

    path = args.checkpoint
    if path is None:
        return
    if path.suffix.lower() != ".npz":
        raise CommandError(f"--checkpoint {path}: the file name must end in .npz")
    if path.is_dir():
        raise CommandError(f"--checkpoint {path}: is a folder; give a file name")
    for name in ("out", "json", "plot"):
        other = getattr(args, name)
        if other is not None and same_file(other, path):
            raise CommandError(f"--{name} and --checkpoint name the same file {path}; give "
                               "each its own name")
    # Kept even if the run fails later: the checkpoint outlives the command.
    prepare_folder(f"--checkpoint {path}", path.parent)


def _check_size(settings: TuneSettings, loop) -> None:
    """Refuse a swarm whose memory cannot fit this machine, before anything is allocated."""
    from flexjoint_mj.budget import (
        available_memory_bytes,
        format_bytes,
        format_seconds,
        largest_count,
        tune_estimate,
    )
    from flexjoint_mj.kinds.registry import get_kind
    from flexjoint_mj.objectives import objective

    goal = objective(settings.objective, **_objective_options(settings))
    fixed = {"dims": int(get_kind(settings.controller).search_space().lower.size),
             "plants": goal.group_size + goal.draws}
    samples = sum(scenario.n_steps + 1 for scenario in loop.scenarios)
    asked = {"particles": settings.particles, "iterations": settings.iterations,
             "samples": samples}
    estimate = tune_estimate(**fixed, **asked)
    available = available_memory_bytes()
    if available is None or estimate.memory_bytes <= available:
        return

    def share(name: str) -> float:
        return (tune_estimate(**fixed, **dict(asked, **{name: 1}))
                .memory_bytes - tune_estimate(**fixed, **dict(asked, **{name: 0})).memory_bytes)

    # The flag whose part of the estimate is largest is the one to make smaller.
    flag = max(asked, key=lambda name: share(name) * asked[name])
    fits = largest_count(share(flag), tune_estimate(**fixed, **dict(asked, **{flag: 0}))
                         .memory_bytes, available)
    unit = {"particles": "--particles", "iterations": "--iterations", "samples": "--duration"}
    per_scenario = fits / len(loop.scenarios)
    limit = (f"{per_scenario * loop.scenario.control_period_s:g}" if flag == "samples"
             else f"{fits}")
    raise CommandError(
        f"{settings.particles} particles x {settings.iterations} iterations of "
        f"{loop.scenario.duration_s:g} s runs need about {format_bytes(estimate.memory_bytes)} "
        f"of memory and {format_seconds(estimate.seconds)}; this machine has "
        f"{format_bytes(available)} available, enough for {unit[flag]} {limit} at most")


def _objective_options(settings: TuneSettings) -> dict:
    """The deployable objective's draws, scenario and variation weights (the paper's: none)."""
    if settings.objective != "deployable":
        return {}
    options = {"draws": settings.plants, "plant_error": settings.plant_error,
               "robust": settings.robust, "scenario_weights": settings.weights}
    if settings.variation_weight is not None:
        options["variation_weight"] = settings.variation_weight
    return options


def _resume_metadata(settings: TuneSettings) -> dict:
    """The tune settings a checkpoint must have been started with to be resumed.

    Ideal sensors leave ``sensors`` out, whatever their (unused) noise seed: the same
    swarm, and a checkpoint from before the sensor flags resumes as it did.
    """
    keys = [key for key in _RESUME_KEYS
            if key != "sensors" or not settings.sensors.ideal]
    metadata = {key: settings.to_dict()[key] for key in keys}
    if settings.variation_weight not in (None, DEPLOYABLE_VARIATION_WEIGHT):
        metadata["variation_weight"] = settings.variation_weight
    if any(settings.integral_gain):
        metadata["integral_gain"] = list(settings.integral_gain)
    # A model other than the nominal plant's: before --model-params the model was that one.
    if settings.model_params not in (None, settings.plant_params):
        metadata["model_params"] = settings.model_params
    return metadata


def _progress(settings: TuneSettings):
    """A callback drawing a tqdm bar on a terminal (and nothing otherwise), and its closer."""
    if not sys.stderr.isatty():
        return (lambda record: None), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=settings.iterations, desc=f"tune {settings.controller}", unit="it",
               file=sys.stderr, leave=False)

    def update(record) -> None:
        bar.n = record.iteration
        bar.set_postfix_str(f"best MRSE {record.best_cost:.6g}", refresh=False)
        bar.refresh()

    return update, bar.close


def _plot_convergence(path: pathlib.Path, history, settings: TuneSettings) -> None:
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from flexjoint_mj.plots import save_figure

    figure = Figure(figsize=(6.4, 4.0), layout="constrained")
    axes = figure.add_subplot()
    iterations = range(1, len(history) + 1)
    finite = [value if math.isfinite(value) else math.nan for value in history]
    axes.plot(iterations, finite, marker=".", color="tab:blue")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_xlabel("iteration")
    axes.set_ylabel("best MRSE (rad)")
    if all(v > 0 for v in finite if math.isfinite(v)):
        axes.set_yscale("log")
    where = "the twin" if settings.plant == "twin" else "MuJoCo"
    axes.set_title(f"PSO on {where}: {settings.controller}, {settings.scenario}"
                   + (f", {settings.disturbance_v:g} V pulse disturbance"
                      if settings.disturbance_v else "")
                   + (f", {settings.delay_s:g} s delay" if settings.delay_s else "")
                   + f", {settings.particles} particles, seed {settings.seed}")
    axes.grid(True, which="both", alpha=0.3)
    save_figure(figure, path)


def _interrupted(settings: TuneSettings, checkpoint: pathlib.Path | None,
                 iteration: int | None, signum: int | None) -> int:
    from flexjoint_mj.interrupts import signal_name

    status = EXIT_INTERRUPTED if signum is None else 128 + signum
    by = "" if signum is None else f" by {signal_name(signum)}"
    return fail(PROG, f"interrupted{by} {_kept(settings, checkpoint, iteration)}", status)


def _kept(settings: TuneSettings, checkpoint: pathlib.Path | None, iteration: int | None,
          again: str = "run the same command again") -> str:
    """What a stopped swarm left, and how to go on."""
    done = f"after iteration {iteration} of {settings.iterations}" if iteration else "early"
    if checkpoint is None:
        return (f"{done}; nothing was kept (give --checkpoint FILE.npz to make a run "
                "resumable)")
    return f"{done}; {checkpoint} holds the last finished iteration: {again} to resume"


def _provenance(settings: TuneSettings, best_cost: float, nominal_mrse: float,
                mujoco: float) -> dict:
    return {
        "produced_by": "python -m flexjoint_mj.tune",
        "version": __version__,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "seed": settings.seed,
        "settings": settings.to_dict(),
        "best_cost_twin": json_number(best_cost),
        "mrse_twin": json_number(nominal_mrse),
        "mrse_mujoco": json_number(mujoco),
    }


def _main(args) -> int:
    from flexjoint_mj.cluster import connect
    from flexjoint_mj.outputs import OutputTransaction

    settings, loop, params = _settings(args)
    _check_size(settings, loop)
    _check_checkpoint(args)
    with OutputTransaction(inputs=[("--checkpoint", args.checkpoint)]) as outputs:
        staged = {name: outputs.reserve(f"--{name}", getattr(args, name), suffixes)
                  for name, suffixes in (("out", (".json",)), ("json", (".json",)),
                                         ("plot", (".png",)))
                  if getattr(args, name) is not None}
        with connect(args.scheduler, progress=sys.stderr.isatty()) as executor:
            return _tune(args, settings, loop, params, outputs, staged, executor)


def _checks(outcome, terms: dict, loop, params, settings: TuneSettings) -> list[dict]:
    """The best controller on MuJoCo per scenario, beside the tuning plant and the nudges."""
    from flexjoint_mj.tuning import mujoco_mrse

    checks = []
    for scenario in loop.scenarios:
        plants = terms["scenarios"][scenario.name]["plants"]
        twin_mrse = plants["nominal"]["mrse"]
        twin_mrse = math.nan if twin_mrse is None else twin_mrse
        mujoco = mujoco_mrse(outcome.controller, scenario, disturbance=loop.disturbance,
                             delay_s=loop.delay_s, params=params,
                             rotor_mount=settings.rotor_mount, integrator=settings.integrator,
                             sensors=settings.sensors)
        gap = (mujoco / twin_mrse - 1.0 if math.isfinite(twin_mrse) and twin_mrse > 0
               else math.nan)
        group = [run["mrse"] for label, run in plants.items() if not label.startswith("draw")]
        spread = (max(group) / min(group) - 1.0 if None not in group and min(group) > 0
                  else math.nan)
        checks.append({"scenario": scenario.name, "mrse_twin": twin_mrse,
                       "mrse_mujoco": mujoco, "relative_gap": gap, "nudge_spread": spread})
    return checks


def _tune(args, settings: TuneSettings, loop, params, outputs, staged: dict,
          executor) -> int:
    from flexjoint_mj.cluster import ClusterLost
    from flexjoint_mj.kinds.files import controller_to_dict, save_controller
    from flexjoint_mj.objectives import objective
    from flexjoint_mj.pso import StopRequest
    from flexjoint_mj.tuning import objective_terms, tune_controller

    goal = objective(settings.objective, **_objective_options(settings))
    resumed = args.checkpoint is not None and args.checkpoint.exists()
    draw, close = _progress(settings)
    stop = StopRequest()
    last = {"iteration": None}

    def callback(record) -> bool:
        last["iteration"] = record.iteration
        draw(record)
        return stop(record)

    start = time.perf_counter()
    try:
        with stop.on_interrupt():
            outcome = tune_controller(
                settings.controller, loop.scenarios, particles=settings.particles,
                iterations=settings.iterations, seed=settings.seed, objective=goal,
                disturbance=loop.disturbance, delay_s=loop.delay_s,
                options=settings.options(), feedforward=settings.feedforward,
                params=params, threads=settings.threads, checkpoint=args.checkpoint,
                callback=callback, metadata=_resume_metadata(settings), executor=executor,
                plant=settings.plant, rotor_mount=settings.rotor_mount,
                integrator=settings.integrator, sensors=settings.sensors,
                integral_gain=settings.integral_gain, model=settings.model(),
                observer=(None if settings.observer is None else
                          ObserverSettings.from_dict(settings.observer)))
    except ClusterLost as error:
        close()
        again = "run the same command again (with a new --scheduler address, or none)"
        raise CommandError(f"{error} {_kept(settings, args.checkpoint, last['iteration'], again)}"
                           ) from None
    except KeyboardInterrupt as error:
        close()
        return _interrupted(settings, args.checkpoint, last["iteration"],
                            getattr(error, "signum", None) or stop.signal)
    close()
    wall_seconds = time.perf_counter() - start
    if outcome.pso.stopped_early:
        return _interrupted(settings, args.checkpoint, outcome.pso.iterations, stop.signal)

    best_cost = float(outcome.pso.fun)
    terms = objective_terms(outcome.controller, loop.scenarios, objective=goal,
                            disturbance=loop.disturbance, delay_s=loop.delay_s,
                            params=params, threads=settings.threads, plant=settings.plant,
                            rotor_mount=settings.rotor_mount, integrator=settings.integrator,
                            sensors=settings.sensors)
    check_start = time.perf_counter()
    checks = _checks(outcome, terms, loop, params, settings)
    check_seconds = time.perf_counter() - check_start
    nominal_mrse = checks[0]["mrse_twin"]
    # The tuned controller first, committed on its own: an optional output that fails
    # below must not lose a finished swarm.
    if "out" in staged:
        save_controller(outcome.controller, staged["out"],
                        meta=_provenance(settings, best_cost, nominal_mrse,
                                         checks[0]["mrse_mujoco"]))
        outputs.commit([args.out])

    print(f"tune {settings.controller} on {settings.scenario} "
          f"({settings.duration_s:g} s, start {settings.start}"
          + (f", disturbance {settings.disturbance_v:g} V" if settings.disturbance_v else "")
          + (f", delay {settings.delay_s:g} s" if settings.delay_s else "")
          + ("" if settings.sensors.ideal
             else f", sensors {settings.sensors.name}")
          + f"): {settings.objective} objective"
          + ("" if settings.variation_weight in (None, DEPLOYABLE_VARIATION_WEIGHT)
             else f" (variation weight {settings.variation_weight:g} rad/V)")
          + f", feed-forward {settings.feedforward}"
          + ("" if not any(settings.integral_gain) else
             ", integral gain {:g}, {:g} V/(rad·s)".format(*settings.integral_gain))
          + ", "
          f"{settings.particles} particles x {settings.iterations} iterations, "
          f"seed {settings.seed}" + (" (resumed)" if resumed else ""))
    where = ("the twin (analytic plant)" if settings.plant == "twin" else "MuJoCo"
             + (" with rotor 2 on link 1" if settings.rotor_mount == "link" else ""))
    print(f"best cost on {where}: {best_cost:.6g} rad after "
          f"{outcome.pso.evaluations} evaluations in {wall_seconds:.1f} s")
    tuned_on = "the twin" if settings.plant == "twin" else "the compiled MuJoCo loop"
    for check in checks:
        gap, spread = 100.0 * check["relative_gap"], 100.0 * check["nudge_spread"]
        print(f"  {check['scenario']}: MRSE {check['mrse_twin']:.6g} rad on {tuned_on}, "
              f"{check['mrse_mujoco']:.6g} on MujocoPlant per step ({gap:+.3g} %); "
              f"physically identical nudges move it by {spread:.3g} %")
        if not abs(check["relative_gap"]) <= GAP_WARNING:
            print(f"warning: {tuned_on} and MuJoCo disagree by more than "
                  f"{100 * GAP_WARNING:g} % on {check['scenario']} with this controller",
                  file=sys.stderr)
    if "out" in staged:
        print(f"wrote {args.out}")
    else:
        print("the tuned controller was not saved: give --out FILE.json to keep it as a "
              "parameter file (simulate --params FILE.json runs it)")

    if "json" in staged:
        payload = {
            "controller": settings.controller,
            "scenario": settings.scenario,
            "best_cost": json_number(best_cost),
            "mrse": json_number(nominal_mrse),
            "terms": terms,
            "objective": goal.to_dict(),
            "evaluations": outcome.pso.evaluations,
            "iterations": outcome.pso.iterations,
            "history": [json_number(v) for v in outcome.pso.history],
            "wall_seconds": wall_seconds,
            "seed": settings.seed,
            "resumed": resumed,
            "settings": settings.to_dict(),
            "search_space": {"kind": outcome.space.kind, **outcome.space.ranges()},
            "best_point": outcome.point.tolist(),
            "best_vector": outcome.vector.tolist(),
            "parameters": controller_to_dict(outcome.controller),
            "mujoco_check": {
                "plant": "MujocoPlant",
                "tuning_plant": settings.plant,
                "rotor_mount": settings.rotor_mount,
                "mrse_twin": json_number(checks[0]["mrse_twin"]),
                "mrse_mujoco": json_number(checks[0]["mrse_mujoco"]),
                "relative_gap": json_number(checks[0]["relative_gap"]),
                "nudge_spread": json_number(checks[0]["nudge_spread"]),
                "scenarios": [{key: (json_number(value) if key != "scenario" else value)
                               for key, value in check.items()} for check in checks],
                "seconds": check_seconds,
            },
            "version": __version__,
        }
        staged["json"].write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n",
                                  encoding="utf-8")
    if "plot" in staged:
        _plot_convergence(staged["plot"], outcome.pso.history, settings)
    for path in outputs.commit():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover - exercised through subprocess tests
    sys.exit(main())
