"""``python -m flexjoint_mj.reproduce``: the reproduction study from the command line.

The command parses and validates its flags, runs :func:`~.study.run_study`, writes the
outputs (:func:`~.report.write_outputs`) and prints the verdicts. Progress goes to
stderr: a tqdm bar per tuning on a terminal, one line per stage otherwise.

The outputs (``report.md``, ``results.json``, the figures and videos, ``--json``,
``DIR/best/``) are checked before the study starts and committed together at the
end (:class:`flexjoint_mj.outputs.OutputTransaction`): a study that fails or is
stopped leaves none of them, and the previous report, if any, stays whole.

Ctrl-C, SIGTERM or SIGHUP during a tuning lets the swarm finish its iteration and keep
its checkpoint, then exits with status 128 + the signal's number (130 for Ctrl-C; a
second signal stops at once, the previous checkpoint staying valid); anywhere else it
stops at once. Either way every finished tuning stays cached in ``DIR/tunings/``, and
the same command resumes. Bad arguments give one line on stderr and exit status 2.
"""

from __future__ import annotations

import contextlib
import pathlib
import shlex
import sys
import time
from collections.abc import Sequence

from flexjoint_mj import __version__
from flexjoint_mj.cli import (
    EXIT_INTERRUPTED,
    CommandError,
    OneLineParser,
    add_plant_arguments,
    add_scenario_argument,
    add_scheduler_argument,
    add_sensor_arguments,
    check_scheduler,
    fail,
    plant_from_args,
    run_command,
    sensors_from_args,
)
from flexjoint_mj.interrupts import Interrupted, handling_signals

__all__ = ["main", "build_parser", "PROG", "DEFAULT_OUT"]

PROG = "python -m flexjoint_mj.reproduce"
DEFAULT_OUT = pathlib.Path("renders") / "reproduction"


def build_parser() -> OneLineParser:
    """Return the argument parser of the ``reproduce`` command."""
    from flexjoint_mj.reproduce.settings import DEFAULT_SEEDS, STUDY_FEEDFORWARD_MODES

    parser = OneLineParser(
        prog=PROG,
        description=(
            "Reproduce the paper's Simulations 1-5 and Table 5 claim by claim: tune T1, IT2 "
            "and PD baselines by PSO over several seeds, compare them, test robustness, and "
            "write a Markdown report with figures and results.json."
        ),
    )
    parser.add_argument("--out", metavar="DIR", type=pathlib.Path, default=DEFAULT_OUT,
                        help=f"output folder (default {DEFAULT_OUT.as_posix()}/); a full run "
                             "caches its tunings in DIR/tunings/")
    parser.add_argument("--quick", action="store_true",
                        help="the shipped tuned files as one seed per kind, the second "
                             "procedures tuned at a tiny swarm, a small robustness study, no "
                             "videos (a few minutes)")
    parser.add_argument("--seeds", metavar="N", type=int, default=None,
                        help=f"PSO seeds per kind in a full run (default {DEFAULT_SEEDS})")
    parser.add_argument("--threads", metavar="N", type=int, default=None,
                        help="worker threads of the twin (default: all cores)")
    parser.add_argument("--json", metavar="FILE", type=pathlib.Path,
                        help="also write results.json to FILE")
    parser.add_argument("--no-videos", action="store_true",
                        help="full run: do not film T1 against IT2")
    parser.add_argument("--feedforward", choices=STUDY_FEEDFORWARD_MODES, default=None,
                        help="reference feed-forward of every procedure's tunings and every "
                             "run, overriding each procedure's own (default: the paper's "
                             "none, the deployable ones' flatness); under flatness the "
                             "gravity-compensated PD is left out (the feed-forward holds "
                             "the gravity voltage); the planned start (flatness+start) is not "
                             "offered: the study's set points start too far from their "
                             "reference for it")
    add_scenario_argument(
        parser, "also run every tuned seed of every kind on this scenario, a registered "
                "one beside the study's own or a scenario file (identify --design writes "
                "them), twin and MuJoCo, reported with Simulation 3")
    add_scheduler_argument(parser)
    add_plant_arguments(parser, rotor_mount=False)
    add_sensor_arguments(parser)
    parser.add_argument("--version", action="version", version=f"flexjoint_mj {__version__}")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (0 ok, 2 bad input, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    command = " ".join([PROG] + [shlex.quote(a) for a in (sys.argv[1:] if argv is None
                                                          else list(argv))])
    return run_command(lambda: _main(args, command), parser.prog)


def _settings(args):
    from flexjoint_mj.reproduce.settings import (
        DEFAULT_SEEDS,
        full_settings,
        quick_settings,
    )

    check_scheduler(args)
    if args.quick and args.seeds is not None:
        raise CommandError("--seeds applies to a full run; --quick uses the shipped tunings")
    if args.quick and args.no_videos:
        raise CommandError("--no-videos applies to a full run; --quick films nothing")
    seeds = DEFAULT_SEEDS if args.seeds is None else args.seeds
    if seeds < 1:
        raise CommandError(f"--seeds {seeds}: give a whole number >= 1")
    if args.threads is not None:
        import numba

        available = numba.config.NUMBA_NUM_THREADS
        if not 1 <= args.threads <= available:
            raise CommandError(f"--threads {args.threads}: give 1 to {available}")
    if args.out.exists() and not args.out.is_dir():
        raise CommandError(f"--out {args.out}: is a file; give a folder")
    plant = {"plant": plant_from_args(args),
             "plant_file": None if args.plant_params is None else str(args.plant_params),
             "sensors": sensors_from_args(args), "feedforward": args.feedforward,
             "scenario": _check_scenario(args.scenario)}
    if args.quick:
        return quick_settings(threads=args.threads, **plant)
    settings = full_settings(seeds=seeds, threads=args.threads, **plant)
    if args.no_videos:
        import dataclasses

        settings = dataclasses.replace(settings, videos=False)
    return settings


def _check_scenario(name: str | None) -> str | None:
    """Return ``--scenario``'s value once it reads as a scenario the study can add."""
    if name is None:
        return None
    from flexjoint_mj.reproduce.settings import study_scenario

    try:
        study_scenario(name)
    except ValueError as error:
        raise CommandError(f"--scenario {name}: {error}") from None
    return name


class _Interrupts:
    """Ctrl-C, SIGTERM or SIGHUP during a tuning: stop after the iteration; a second one,
    or one elsewhere: now (:class:`~flexjoint_mj.interrupts.Interrupted`)."""

    def __init__(self) -> None:
        self.tuning = False
        self.requested = False
        self.signum: int | None = None
        self._handlers = contextlib.ExitStack()

    def _handle(self, signum, frame) -> None:
        if self.tuning and not self.requested:
            self.requested, self.signum = True, signum
            return
        raise Interrupted(signum)

    def __enter__(self) -> _Interrupts:
        self._handlers.enter_context(handling_signals(self._handle))
        return self

    def __exit__(self, *exc) -> None:
        self._handlers.close()


def _progress(interrupts: _Interrupts):
    """Return the stderr progress receiver of the study."""
    # The class is built here, not at import, so that the study's modules (and numba)
    # load only once the arguments have been checked: bad flags fail in a blink.
    from flexjoint_mj.reproduce.study import Progress

    terminal = sys.stderr.isatty()

    class Lines(Progress):
        """One line per stage and per tuning; a tqdm bar per tuning on a terminal."""

        def __init__(self) -> None:
            self.bar = None

        def close(self) -> None:
            """Remove the progress bar, if one is drawn."""
            if self.bar is not None:
                self.bar.close()
                self.bar = None

        def stage(self, name: str, index: int, total: int) -> None:
            self.close()
            interrupts.tuning = name == "tuning"
            print(f"[{index}/{total}] {name}", file=sys.stderr, flush=True)

        def tuning(self, kind: str, seed: int, how: str, iterations: int) -> None:
            self.close()
            words = {"cache": "cached", "resume": "resuming", "new": "tuning"}[how]
            if terminal and how != "cache":
                from tqdm import tqdm

                self.bar = tqdm(total=iterations, desc=f"  {kind} seed {seed}", unit="it",
                                file=sys.stderr, leave=False)
            else:
                print(f"  {kind} seed {seed}: {words}", file=sys.stderr, flush=True)

        def iteration(self, record) -> None:
            if self.bar is not None:
                self.bar.n = record.iteration
                self.bar.set_postfix_str(f"best MRSE {record.best_cost:.5g}", refresh=False)
                self.bar.refresh()

        def stop_requested(self) -> bool:
            return interrupts.requested

        def report_stage(self, name: str) -> None:
            self.close()
            interrupts.tuning = False
            print(f"[report] {name}", file=sys.stderr, flush=True)

    return Lines()


def _reserve(outputs, args, settings) -> None:
    """Check and stage the outputs known before the study: the report, results.json, --json."""
    from flexjoint_mj.controllers import TUNED_DIR

    if settings.quick:
        for kind in settings.paper_kinds():
            outputs.add_input("a shipped tuning", TUNED_DIR / f"{kind.name}.json")
    if args.scenario is not None and args.scenario.lower().endswith(".json"):
        outputs.add_input("--scenario", args.scenario)
    outputs.prepare(f"--out {args.out}", args.out)
    outputs.reserve("--out", args.out / "results.json", (".json",))
    outputs.reserve("--out", args.out / "report.md", (".md",))
    if args.json is not None:
        outputs.reserve("--json", args.json, (".json",))


def _main(args, command: str) -> int:
    from flexjoint_mj.outputs import OutputTransaction

    settings = _settings(args)
    with OutputTransaction() as outputs:
        _reserve(outputs, args, settings)
        if settings.videos:
            from flexjoint_mj._gl import check_rendering

            check_rendering()
        from flexjoint_mj.reproduce.tuning import check_cache

        cache = args.out / "tunings"
        if not settings.quick:
            check_cache(settings.tuning, cache, kinds=settings.paper_kinds(),
                        plant=settings.plant)
        second = cache / ("quick" if settings.quick else "")
        for procedure in settings.procedures:
            check_cache(procedure.tuning, second / procedure.name,
                        kinds=procedure.study_kinds(), plant=settings.plant)
        from flexjoint_mj.cluster import connect

        with connect(args.scheduler, progress=sys.stderr.isatty()) as executor:
            return _study(args, command, settings, outputs, executor)


def _study(args, command: str, settings, outputs, executor) -> int:
    from flexjoint_mj.cluster import ClusterLost
    from flexjoint_mj.reproduce.report import write_outputs
    from flexjoint_mj.reproduce.study import run_study
    from flexjoint_mj.reproduce.tuning import TuningInterrupted

    start = time.perf_counter()
    with _Interrupts() as interrupts:
        progress = _progress(interrupts)
        try:
            results = run_study(settings, args.out, progress=progress, executor=executor)
        except ClusterLost as error:
            progress.close()
            kept = ("" if settings.quick else f"; {args.out / 'tunings'} keeps every finished "
                    "tuning and the checkpoint of the one running")
            raise CommandError(f"{error}{kept}: run the same command again (with a new "
                               "--scheduler address, or none) to go on") from None
        except TuningInterrupted as stopped:
            progress.close()
            status = EXIT_INTERRUPTED if interrupts.signum is None else 128 + interrupts.signum
            return fail(PROG, str(stopped), status)
        progress.report_stage("study done")
        payload = write_outputs(results, args.out, wall_s=time.perf_counter() - start,
                                command=command, extra_json=args.json,
                                on_stage=progress.report_stage, outputs=outputs)
        if not settings.quick:
            _write_best(results, args.out, settings, outputs)
        outputs.commit()
    for claim in results.claims:
        print(f"{claim.verdict:>15}  {claim.claim}")
    print(f"wrote {args.out / 'report.md'}, {args.out / 'results.json'} and "
          f"{len(payload['figures'])} figures"
          + (f", {len(payload['videos'])} videos" if payload["videos"] else ""))
    print(f"wall time {payload['meta']['wall_seconds']:.0f} s")
    return 0


def _write_best(results, out_dir: pathlib.Path, settings, outputs) -> None:
    """Write each kind's best seed to ``DIR/best/<kind>.json``, ready to ship."""
    from flexjoint_mj.controllers import save_controller
    from flexjoint_mj.reproduce.tuning import ship_meta

    for name, tuning in results.best.items():
        staged = outputs.reserve("--out", out_dir / "best" / f"{name}.json", (".json",))
        save_controller(tuning.controller, staged,
                        meta=ship_meta(tuning, seeds=settings.tuning.seeds,
                                       feedforward=settings.feedforward_override))
