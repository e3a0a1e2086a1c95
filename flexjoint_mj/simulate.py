"""``python -m flexjoint_mj.simulate``: run a scenario, print its metrics, plot it, film it.

The command only parses, dispatches and writes files; the work is done by
:mod:`flexjoint_mj.simulation` (:func:`simulate`, re-exported here, and the plant
registry), :mod:`flexjoint_mj.plots` and :mod:`flexjoint_mj.filming`. Choices come
from the registries: scenarios from :mod:`flexjoint_mj.scenarios`, presets from the
fuzzy package, controller kinds from :mod:`flexjoint_mj.kinds`.

With no output flag it prints the metrics table and writes
``renders/<scenario>-<controller>.png`` and ``.mp4`` (relative to the working
directory). Any of ``--json``, ``--plot``, ``--video``, ``--save``, ``--still`` selects
exactly the outputs asked for. Before the run every output is checked (a suffix that suits
it, writable, neither the controller file read nor another output), the run's memory is
estimated (:mod:`flexjoint_mj.budget`), and a run that renders makes sure that it can;
bad input gives one line on stderr and exit status 2, before anything is written. The
outputs are committed together at the end (:class:`flexjoint_mj.outputs.OutputTransaction`):
a failure or a signal leaves none of them.
"""

from __future__ import annotations

import json
import math
import pathlib
import sys
from collections.abc import Sequence
from typing import Any

from flexjoint_mj import __version__
from flexjoint_mj.cli import (
    CommandError,
    OneLineParser,
    add_loop_arguments,
    add_model_argument,
    add_plant_arguments,
    add_sensor_arguments,
    input_files,
    loop_settings,
    model_from_args,
    plant_from_args,
    run_command,
    sensors_from_args,
)
from flexjoint_mj.feedforward import FEEDFORWARD_MODES
from flexjoint_mj.metrics import MetricSettings
from flexjoint_mj.outputs import OutputTransaction
from flexjoint_mj.simulation import PLANTS, RunResult, result_dict, simulate

__all__ = ["main", "build_parser", "RunResult", "simulate", "PLANTS"]

_COMPARED_KINDS = ("t1", "it2")
TUNINGS = ("deployable", "paper")  # flexjoint_mj.controllers.TUNINGS, without its import
# The set the command runs by default.
DEFAULT_TUNING = "deployable"


def build_parser() -> OneLineParser:
    """Return the argument parser of the ``simulate`` command."""
    from flexjoint_mj.controllers import controller_kinds

    parser = OneLineParser(
        prog="python -m flexjoint_mj.simulate",
        description=(
            "Simulate the two-link flexible-joint robot under T1, IT2 fuzzy or PD "
            "voltage control: print the metrics, write a plot and an MP4 video."
        ),
    )
    kinds = tuple(k for k in controller_kinds()) + ("both",)
    parser.add_argument(
        "--controller", choices=kinds, default=None,
        help="controller kind (default it2, or the kind of --params); 'both' runs "
             "t1 and it2 and overlays them",
    )
    parser.add_argument(
        "--plant", choices=tuple(PLANTS), default="mujoco",
        help="MuJoCo model with the motor-electrics layer, or the analytic model (default mujoco)",
    )
    add_plant_arguments(parser)
    add_model_argument(parser)
    add_sensor_arguments(parser)
    parser.add_argument(
        "--integrator", choices=("auto", "ark", "rk4"), default="auto",
        help="the plant's integrator: the adaptive IMEX scheme (ark), fixed 0.5 ms RK4 (the "
             "first releases'), or auto (default: ark, rk4 for coulomb_eps = 0)",
    )
    parser.add_argument("--params", metavar="FILE", type=pathlib.Path,
                        help="controller parameter file (JSON, as written by tune --out)")
    parser.add_argument("--preset", metavar="NAME",
                        help="one of the paper's scaling-factor presets: "
                             + ", ".join(_preset_names()))
    parser.add_argument("--tuning", choices=TUNINGS, default=DEFAULT_TUNING,
                        help="which shipped tunings run when neither --params nor --preset is "
                             "given: deployable (tuned per scenario, with feed-forward) or the "
                             f"paper procedure's (default {DEFAULT_TUNING})")
    parser.add_argument("--feedforward", choices=FEEDFORWARD_MODES, default=None,
                        help="reference feed-forward, overriding the controller's own "
                             "(flatness: from the reference and the controller's model; "
                             "flatness+start: the same after a planned start from the "
                             "scenario's initial state onto the reference; +adaptive: "
                             "corrected online by the motors' identified voltage "
                             "equations)")
    add_loop_arguments(parser)
    parser.add_argument("--json", metavar="FILE", type=pathlib.Path,
                        help="write the results as JSON")
    parser.add_argument("--plot", metavar="FILE.png", type=pathlib.Path,
                        help="write the plot (angles, errors, voltages, currents)")
    parser.add_argument("--video", metavar="FILE.mp4", type=pathlib.Path,
                        help="write an MP4 video of the arm (ghost: desired pose)")
    parser.add_argument("--save", metavar="FILE", type=pathlib.Path,
                        help="save the trajectory (.npz, loadable, or .csv)")
    parser.add_argument("--still", metavar="FILE.png", type=pathlib.Path,
                        help="write one video frame as a picture (time: --still-time)")
    parser.add_argument("--still-time", metavar="SECONDS", type=float, default=None,
                        help="simulated time of the --still frame (default: halfway)")
    parser.add_argument("--dpi", type=int, default=100,
                        help="resolution of the plot, dots per inch (default 100)")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="video frames per second of simulated time (default 30)")
    parser.add_argument("--version", action="version", version=f"flexjoint_mj {__version__}")
    return parser


def _preset_names() -> tuple[str, ...]:
    from flexjoint_mj.fuzzy.presets import preset_names

    return preset_names()


def format_table(runs: Sequence[RunResult], header: str) -> str:
    """Return the metrics of one or more runs as an aligned text table.

    Overshoot and settling time read "n/a" on a joint whose reference is not a set
    point (they are step-response figures); "—" marks a value that does not exist
    (a run that does not settle, or diverged).
    """
    # (row name, values of a run, whether the row is a step-response figure); the
    # reversal rows name their dead band, which differs from the acceptance's 0.5 V.
    thresholds = MetricSettings()
    rows = [
        ("MRSE (rad)", lambda m: [m.mrse], False),
        ("max |e| (rad)", lambda m: m.max_abs_error, False),
        ("overshoot (%)", lambda m: m.overshoot, True),
        ("settling time, 2 % (s)", lambda m: m.settling_time_s, True),
        ("steady-state |e| (rad)", lambda m: m.steady_state_error, False),
        ("peak |u| (V)", lambda m: m.peak_voltage, False),
        ("RMS u (V)", lambda m: m.rms_voltage, False),
        (f"error-rate reversals, ±{thresholds.rate_dead_band:g} rad/s", lambda m: m.oscillation,
         False),
        (f"voltage reversals, ±{thresholds.voltage_dead_band:g} V",
         lambda m: m.voltage_sign_changes, False),
    ]
    columns = [f"{run.label} j{j}" for run in runs for j in (1, 2)]
    width = max(len(r[0]) for r in rows) + 2
    lines = [header, " " * width + "".join(f"{c:>12}" for c in columns)]
    for name, pick, step_response in rows:
        cells = []
        for run in runs:
            values = list(pick(run.metrics))
            if len(values) == 1:
                cells += [_cell(values[0]), ""]
            else:
                cells += ["n/a" if step_response and not applies else _cell(v)
                          for v, applies in zip(values, run.metrics.set_point, strict=True)]
        lines.append(f"{name:<{width}}" + "".join(f"{c:>12}" for c in cells))
    for run in runs:
        if run.trajectory.diverged:
            reason = run.trajectory.meta.get("stop_reason", "diverged")
            lines.append(f"{run.label}: run stopped early: {reason}")
    return "\n".join(lines)


def _cell(value: float) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    if value != 0.0 and (abs(value) < 1e-3 or abs(value) >= 1e4):
        return f"{value:.3e}"
    return f"{value:.4f}" if abs(value) < 10 else f"{value:.2f}"


_OUTPUTS = {"json": (".json",), "plot": (".png",), "video": (".mp4",),
            "save": (".npz", ".csv"), "still": (".png",)}
"""Each output flag and the suffixes that suit it."""


def _output_paths(args, scenario_name: str, label: str) -> dict[str, tuple[str, pathlib.Path]]:
    """Return each output asked for (or the default ones) as ``name: (label, path)``."""
    chosen = {name: (f"--{name}", getattr(args, name)) for name in _OUTPUTS
              if getattr(args, name) is not None}
    if not chosen:
        base = pathlib.Path("renders") / f"{scenario_name}-{label}"
        chosen = {"plot": ("the default plot", base.with_suffix(".png")),
                  "video": ("the default video", base.with_suffix(".mp4"))}
    return chosen


def _check_size(args, settings, runs: int, outputs) -> None:
    """Refuse a run whose memory cannot fit this machine, before anything is allocated."""
    from flexjoint_mj.budget import (
        available_memory_bytes,
        format_bytes,
        format_seconds,
        largest_count,
        simulate_estimate,
    )

    scenario = settings.scenario
    samples = scenario.n_steps + 1
    frames = scenario.duration_s * args.fps + 1 if "video" in outputs else 0.0
    save = outputs.get("save")
    asked = dict(runs=runs, plant=args.plant, plot="plot" in outputs,
                 csv=save is not None and save[1].suffix.lower() == ".csv",
                 frames=frames, panels=runs)
    estimate = simulate_estimate(samples, **asked)
    available = available_memory_bytes()
    if available is None or estimate.memory_bytes <= available:
        return
    per_sample = simulate_estimate(1.0, **dict(asked, frames=0.0)).memory_bytes
    fixed = simulate_estimate(0.0, **dict(asked, frames=0.0)).memory_bytes
    fits_s = max(largest_count(per_sample - fixed, fixed, available) - 1, 0) \
        * scenario.control_period_s
    raise CommandError(
        f"--duration {scenario.duration_s:g}: {samples:.3g} samples at "
        f"{1.0 / scenario.control_period_s:g} Hz need about "
        f"{format_bytes(estimate.memory_bytes)} of memory and "
        f"{format_seconds(estimate.seconds)}; this machine has "
        f"{format_bytes(available)} available, enough for --duration "
        f"{int(fits_s) if fits_s >= 10 else round(fits_s, 3):g} at most")


def _resolve_runs(args, scenario: str, model=None
                  ) -> list[tuple[str, Any, str, pathlib.Path | None]]:
    """Return ``(kind, controller, source, file read)`` of each run asked for.

    ``model`` (``--model-params``) replaces each controller's own model; None keeps it.
    """
    from flexjoint_mj.controllers import resolve_controller, tuned_path
    from flexjoint_mj.kinds.files import with_model

    if args.controller == "both":
        if args.params is not None:
            raise CommandError("--controller both compares the shipped or preset t1 and it2; "
                               "drop --params")
        if args.save is not None:
            raise CommandError("--save writes one trajectory: choose one controller, not "
                               "--controller both")
        kinds = _COMPARED_KINDS
    else:
        kinds = (args.controller,)
    runs = []
    for kind in kinds:
        controller = resolve_controller(kind, params_file=args.params, preset_name=args.preset,
                                        scenario=scenario, tuning=args.tuning,
                                        feedforward=args.feedforward)
        if model is not None:
            controller = with_model(controller, model)
        if args.params is not None:
            source, read = str(args.params), args.params
        elif args.preset is not None:
            source, read = f"preset {args.preset}", None
        else:
            source = f"shipped {args.tuning} tuning {controller.kind}" + (
                f" ({scenario})" if args.tuning == "deployable" else "")
            read = tuned_path(controller.kind, scenario, tuning=args.tuning)
        runs.append((controller.kind, controller, source, read))
    return runs


def _title(scenario_name: str, plant: str, settings) -> str:
    """The plot's title: scenario, plant, and the disturbance and delay when there are any."""
    title = f"{scenario_name} on the {plant} plant"
    if settings.disturbance is not None:
        title += f", {settings.disturbance.amplitude_v:g} V pulse disturbance"
    if settings.delay_s:
        title += f", {settings.delay_s:g} s feedback delay"
    return title


def _write_outputs(results: list[RunResult], staged: dict[str, pathlib.Path], *, plant: str,
                   sources: list[str], fps: float, still_time: float | None, dpi: int,
                   title: str, plant_file: str | None = None,
                   model_file: str | None = None) -> dict[str, str]:
    """Write each output to its staged file; return what to say about each, by name."""
    notes = {}
    if "json" in staged:
        records = [result_dict(r, plant=plant, source=s, plant_file=plant_file,
                               model_file=model_file)
                   for r, s in zip(results, sources, strict=True)]
        payload = records[0] if len(records) == 1 else {
            "scenario": records[0]["scenario"], "controller": "both", "plant": plant,
            "runs": records,
        }
        staged["json"].write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n",
                                  encoding="utf-8")
        notes["json"] = ""
    if "save" in staged:
        results[0].trajectory.save(staged["save"])
        notes["save"] = ""
    if "plot" in staged:
        from flexjoint_mj.plots import plot_runs, save_figure

        figure = plot_runs({r.label: r.trajectory for r in results}, title=title)
        save_figure(figure, staged["plot"], dpi=dpi)
        notes["plot"] = ""
    if "still" in staged:
        from flexjoint_mj.filming import still_frame

        shown = still_frame([(r.label, r.trajectory) for r in results], staged["still"],
                            time_s=still_time)
        notes["still"] = f" (t = {shown:g} s)"
    if "video" in staged:
        from flexjoint_mj.filming import film_runs

        frames = film_runs([(r.label, r.trajectory) for r in results], staged["video"], fps=fps)
        notes["video"] = f" ({frames} frames at {fps:g} fps)"
    return notes


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_command(lambda: _main(args), parser.prog)


def _main(args) -> int:
    settings = loop_settings(args)
    control_rate_hz = 1.0 / settings.scenario.control_period_s
    if not (math.isfinite(args.fps) and args.fps > 0):
        raise CommandError(f"--fps {args.fps}: must be a positive number")
    if args.fps > control_rate_hz * (1.0 + 1e-12):
        raise CommandError(f"--fps {args.fps:g}: above the control rate of {control_rate_hz:g} Hz "
                           "(a frame would repeat the sample before it); choose at most "
                           f"{control_rate_hz:g}")
    if not 20 <= args.dpi <= 600:
        raise CommandError(f"--dpi {args.dpi}: choose 20 to 600 dots per inch")
    if args.still_time is not None:
        if args.still is None:
            raise CommandError("--still-time needs --still FILE.png")
        duration = settings.scenario.duration_s
        if not (math.isfinite(args.still_time) and 0.0 <= args.still_time <= duration):
            raise CommandError(f"--still-time {args.still_time}: must lie in [0, {duration:g}] s")
    params = plant_from_args(args)
    model = model_from_args(args)
    sensors = sensors_from_args(args)
    if args.rotor_mount != "base" and args.plant != "mujoco":
        raise CommandError(f"--rotor-mount {args.rotor_mount} (rotor 2 on link 1) is a MuJoCo "
                           f"model; the {args.plant} plant is the reduced one: use "
                           "--plant mujoco")
    # A scenario file names the scenario whose shipped tunings its experiment uses.
    planned = _resolve_runs(args, getattr(settings.scenario, "tuned_for", None)
                            or settings.scenario.name, model)
    label = "both" if len(planned) > 1 else planned[0][0]
    asked = _output_paths(args, settings.scenario.name, label)
    _check_size(args, settings, len(planned), asked)
    inputs = [("--params" if args.params is not None else "the shipped tuning", read)
              for *_, read in planned] + input_files(args)
    with OutputTransaction(inputs=inputs) as outputs:
        staged = {name: outputs.reserve(flag, path, _OUTPUTS[name])
                  for name, (flag, path) in asked.items()}
        if "video" in staged or "still" in staged:
            from flexjoint_mj._gl import check_rendering

            check_rendering()
        results = [
            simulate(controller, settings.scenario, plant=args.plant,
                     disturbance=settings.disturbance, delay_s=settings.delay_s, label=kind,
                     params=params, rotor_mount=args.rotor_mount, integrator=args.integrator,
                     sensors=sensors)
            for kind, controller, *_ in planned
        ]
        header = (
            f"{settings.scenario.name} · {args.plant} plant"
            + (f" ({args.plant_params})" if args.plant_params is not None else "")
            + (f", controller model {args.model_params}" if args.model_params is not None
               else "")
            + (", rotor 2 on link 1" if args.rotor_mount == "link" else "") + " · "
            f"{settings.scenario.duration_s:g} s at {control_rate_hz:g} Hz"
            + (f" · disturbance {settings.disturbance.amplitude_v:g} V"
               if settings.disturbance else "")
            + (f" · delay {settings.delay_s:g} s" if settings.delay_s else "")
            + ("" if sensors.ideal else f" · sensors {sensors.name}")
        )
        print(format_table(results, header))
        notes = _write_outputs(results, staged, plant=args.plant,
                               sources=[source for _, _, source, _ in planned], fps=args.fps,
                               still_time=args.still_time, dpi=args.dpi,
                               title=_title(settings.scenario.name, args.plant, settings),
                               plant_file=None if args.plant_params is None
                               else str(args.plant_params),
                               model_file=None if args.model_params is None
                               else str(args.model_params))
        outputs.commit()
    for name, (_, path) in asked.items():
        print(f"wrote {path}{notes[name]}")
    return 0


if __name__ == "__main__":  # pragma: no cover - exercised through subprocess tests
    sys.exit(main())
