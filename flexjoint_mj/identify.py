"""``python -m flexjoint_mj.identify``: identify an arm's constants from recorded runs.

Two modes (docs/identification.md):

- ``identify RUN [RUN ...] --out PLANT.json``: fit the constants of
  :mod:`flexjoint_mj.identification` to recorded runs (run files as ``simulate --save``
  writes them) and write a plant file every command loads (``--plant-params``);
  ``--json`` adds the estimates and their 95 % intervals, ``--report DIR`` a report;
- ``identify --design OUT.json``: write a safe excitation experiment, a scenario file
  (``--scenario OUT.json`` on any command), and print the intervals it is expected to
  give; with ``--scenario NAME|FILE.json``, assess that experiment instead.

This module parses and dispatches; the mathematics is in
:mod:`flexjoint_mj.identification`.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys
import time
from collections.abc import Sequence

from flexjoint_mj.cli import (
    CommandError,
    OneLineParser,
    add_sensor_arguments,
    input_files,
    plant_from_args,
    run_command,
    sensors_from_args,
)

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Return the command's argument parser."""
    parser = OneLineParser(
        prog="python -m flexjoint_mj.identify",
        description="Identify the arm's constants (friction, damping, stiffness, inertias) "
                    "from recorded runs and write a plant file; or design an excitation "
                    "experiment (--design).")
    parser.add_argument("runs", metavar="RUN", nargs="*", type=pathlib.Path,
                        help="recorded run files (.npz or .csv: time_s, voltage, q_measured, "
                             "qm_measured, optionally current)")
    parser.add_argument("--out", metavar="PLANT.json", type=pathlib.Path,
                        help="write the identified plant (a plant file)")
    parser.add_argument("--fit", metavar="NAME[,NAME...]", default=None,
                        help="PlantParams fields to fit, both joints each (default: every "
                             "one of m, I, b, c, J, B, K the runs can identify)")
    parser.add_argument("--plant-params", metavar="FILE.json", type=pathlib.Path,
                        help="the constants not fitted, and the fit's start (datasheet values "
                             "of R, L, Km, Kb, the geometry); default the paper's plant")
    add_sensor_arguments(parser)
    parser.add_argument("--validate", metavar="RUN", type=pathlib.Path,
                        help="a held-out run: not fitted, replayed on the identified plant")
    parser.add_argument("--report", metavar="DIR", type=pathlib.Path,
                        help="write a report (report.md and PNG figures) into DIR")
    parser.add_argument("--json", metavar="FILE", type=pathlib.Path,
                        help="write the estimates, 95 %% intervals and timings as JSON")
    parser.add_argument("--rotor-mount", choices=("base", "link"), default="base",
                        help="where rotor 2 sits on the arm: the base (rollouts on the twin, "
                             "default) or link 1 (rollouts on MuJoCo)")
    parser.add_argument("--solver", choices=("scipy", "mujoco"), default="scipy",
                        help="least-squares solver: scipy.optimize.least_squares (default) or "
                             "mujoco.minimize.least_squares")
    parser.add_argument("--design", metavar="OUT.json", type=pathlib.Path,
                        help="write an excitation experiment (a scenario file) instead")
    parser.add_argument("--duration", metavar="SECONDS", type=float, default=None,
                        help="--design: the experiment's length (default 30 s)")
    parser.add_argument("--scenario", metavar="NAME|FILE.json", default=None,
                        help="--design: assess this experiment instead of designing one")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    command = "python -m flexjoint_mj.identify " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    return run_command(lambda: _main(args, command), parser.prog)


def _main(args, command: str) -> int:
    if args.design is not None:
        return _design(args)
    for flag in ("duration", "scenario"):
        if getattr(args, flag) is not None:
            raise CommandError(f"--{flag} belongs to --design")
    return _identify(args, command)


def _design(args) -> int:
    from flexjoint_mj.identification.design import (
        DesignSettings,
        assess_experiment,
        design_experiment,
    )
    from flexjoint_mj.outputs import OutputTransaction
    from flexjoint_mj.scenario_files import resolve_scenario, write_scenario_file

    extra = [flag for flag, value in (("RUN", args.runs), ("--out", args.out),
                                      ("--fit", args.fit), ("--report", args.report),
                                      ("--validate", args.validate)) if value]
    if extra:
        raise CommandError(f"--design writes an experiment; {', '.join(extra)} belong to an "
                           "identification")
    nominal = plant_from_args(args)
    sensors = sensors_from_args(args) if args.sensors != "ideal" else None
    settings = DesignSettings()
    if args.duration is not None:
        if not (args.duration >= 2.0 and args.duration <= 600.0):
            raise CommandError(f"--duration {args.duration}: give 2 to 600 s")
        settings = DesignSettings(duration_s=args.duration)
    scenario = None
    if args.scenario is not None:
        if args.duration is not None:
            raise CommandError("--duration designs a new experiment; --scenario assesses one "
                               "as it is")
        try:
            scenario = resolve_scenario(args.scenario)
        except ValueError as error:
            raise CommandError(f"--scenario: {error}") from None
    from flexjoint_mj.sensors import REALISTIC

    sensors = REALISTIC if sensors is None else sensors
    started = time.perf_counter()
    with OutputTransaction(inputs=input_files(args)) as outputs:
        staged = outputs.reserve("--design", args.design, (".json",))
        json_path = (outputs.reserve("--json", args.json, (".json",))
                     if args.json is not None else None)
        if scenario is None:
            design = design_experiment(settings, nominal=nominal, sensors=sensors)
        else:
            design = assess_experiment(scenario, nominal=nominal, sensors=sensors)
        wall = time.perf_counter() - started
        write_scenario_file(design.scenario, staged)
        if json_path is not None:
            _write_json(json_path, {**design.scenario.meta, "wall_seconds": wall})
        outputs.commit()
    print(f"experiment {design.scenario.name}: {design.scenario.duration_s:g} s, peak voltage "
          f"{design.peak_voltage_v[0]:.1f}, {design.peak_voltage_v[1]:.1f} V, q1 in "
          f"[{design.q_range_rad[0, 0]:.3f}, {design.q_range_rad[1, 0]:.3f}], q2 in "
          f"[{design.q_range_rad[0, 1]:.3f}, {design.q_range_rad[1, 1]:.3f}] rad "
          f"(nominal plant, {sensors.name} sensors)")
    print(f"information matrix condition number {design.condition_number:.3g}; expected 95 % "
          "half-widths (white measurement at the encoders' resolution):")
    for label, half in zip(design.labels, design.half_width, strict=True):
        print(f"  {label:<14} ±{100.0 * half:.2g} %")
    print(f"wrote {args.design} ({wall:.1f} s); run it with: python -m flexjoint_mj.simulate "
          f"--scenario {args.design} --controller {design.scenario.meta['controller']} "
          f"--sensors {sensors.name} --save RUN.npz")
    return 0


def _identify(args, command: str) -> int:
    from flexjoint_mj.identification.fit import identify
    from flexjoint_mj.identification.measurement import MeasurementModel
    from flexjoint_mj.identification.parameters import (
        DEFAULT_CANDIDATES,
        Terms,
        parse_fit,
        terms_of,
    )
    from flexjoint_mj.identification.report import report_files, validate, write_report
    from flexjoint_mj.identification.runs import RunError, read_run
    from flexjoint_mj.outputs import OutputTransaction

    if not args.runs:
        raise CommandError("give at least one recorded run (RUN), or --design OUT.json")
    if args.out is None:
        raise CommandError("--out PLANT.json is required: where the identified plant goes")
    fields = DEFAULT_CANDIDATES
    if args.fit is not None:
        try:
            fields = parse_fit(args.fit)
        except ValueError as error:
            raise CommandError(str(error)) from None
    base = plant_from_args(args)
    sensors = sensors_from_args(args)
    try:
        runs = [read_run(path, voltage_limit_v=base.voltage_limit) for path in args.runs]
        held_out = (read_run(args.validate, voltage_limit_v=base.voltage_limit)
                    if args.validate is not None else None)
    except RunError as error:
        raise CommandError(str(error)) from None
    plant = "mujoco" if args.rotor_mount == "link" else "twin"
    inputs = [("RUN", path) for path in args.runs] + input_files(args) + (
        [("--validate", args.validate)] if args.validate is not None else [])
    with OutputTransaction(inputs=inputs) as outputs:
        out_path = outputs.reserve("--out", args.out, (".json",))
        json_path = (outputs.reserve("--json", args.json, (".json",))
                     if args.json is not None else None)
        report_paths = {}
        if args.report is not None:
            report_paths = {name: outputs.reserve("--report", args.report / name,
                                                  (pathlib.Path(name).suffix,))
                            for name in report_files()}
        try:
            result = identify(runs, Terms(terms_of(fields), base),
                              MeasurementModel.from_sensors(sensors), plant=plant,
                              rotor_mount=args.rotor_mount, solver=args.solver,
                              drop_unidentifiable=args.fit is None)
        except ValueError as error:
            raise CommandError(str(error)) from None
        fitted = set(result.terms.labels)
        not_fitted = [t.label for t in terms_of(fields) if t.label not in fitted]
        validation = (validate(result, held_out, plant=plant, rotor_mount=args.rotor_mount)
                      if held_out is not None else None)
        _write_json(out_path, result.plant.to_dict())
        if json_path is not None:
            _write_json(json_path, _record(result, runs, validation, not_fitted, sensors,
                                           args))
        if report_paths:
            write_report(report_paths, result, runs, validation, not_fitted, command)
        outputs.commit()
    _print_table(result, not_fitted, validation)
    written = [args.out] + [p for p in (args.json, args.report) if p is not None]
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _pairs(result, values) -> dict:
    """Per field, ``[joint 1, joint 2]`` of ``values`` (None for a joint not fitted)."""
    out: dict = {}
    for term, value in zip(result.terms.terms, values, strict=True):
        out.setdefault(term.field, [None, None])[term.joint] = value
    return out


def _record(result, runs, validation, not_fitted, sensors, args) -> dict:
    import numpy as np

    intervals = [[float(lo), float(hi)] for lo, hi in zip(result.lower, result.upper,
                                                          strict=True)]
    return {
        "fitted": sorted({t.field for t in result.terms.terms},
                         key=[t.field for t in result.terms.terms].index),
        "terms": list(result.terms.labels),
        "estimates": _pairs(result, [float(v) for v in result.estimates]),
        "intervals": _pairs(result, intervals),
        "wall_seconds": result.wall_seconds,
        "start": _pairs(result, [float(v) for v in result.terms.values(result.start)]),
        "not_identifiable": not_fitted,
        "weak_directions": result.identifiability.weak_directions,
        "correlation": np.round(result.correlation, 6).tolist(),
        "channels": list(result.channels),
        "residual_rms": {run.name: dict(zip(result.channels, row.tolist(), strict=True))
                         for run, row in zip(runs, result.residual_rms, strict=True)},
        "covariance": {"blocks": result.covariance.blocks,
                       "block_samples": result.covariance.block_samples,
                       "t_quantile": result.covariance.t_quantile,
                       "colour_factor": result.covariance.colour_factor.tolist()},
        "validation": None if validation is None else {
            "run": validation.run.name, "rms_rad": validation.rms_rad.tolist()},
        "runs": [run.name for run in runs], "sensors": sensors.to_dict(),
        "solver": result.solver, "iterations": result.iterations,
        "converged": result.converged,
        "rollouts": result.rollouts, "rotor_mount": args.rotor_mount,
        "plant_file": None if args.plant_params is None else str(args.plant_params),
        "plant_params": result.plant.to_dict(),
    }


def _write_json(path, data) -> None:
    from flexjoint_mj.atomic import atomic_write
    from flexjoint_mj.jsonutil import clean

    with atomic_write(path, "w") as handle:
        json.dump(clean(data), handle, indent=1, allow_nan=False)
        handle.write("\n")


def _print_table(result, not_fitted, validation) -> None:
    print(f"{'constant':<14} {'estimate':>12}  95 % interval")
    for label, value, low, high in zip(result.terms.labels, result.estimates, result.lower,
                                       result.upper, strict=True):
        print(f"{label:<14} {value:>12.6g}  [{low:.6g}, {high:.6g}]")
    if not_fitted:
        print("not identifiable from these runs (kept): " + ", ".join(not_fitted))
    if validation is not None:
        print(f"held-out run {validation.run.name}: link-angle RMS "
              f"{validation.rms_rad[0]:.3g}, {validation.rms_rad[1]:.3g} rad")
    print(f"{result.iterations} Jacobians, {result.rollouts} rollouts, "
          f"{result.wall_seconds:.1f} s"
          + ("" if result.converged else "; the fine pass ran out of evaluations before "
             "its tolerance: the estimates may not be the optimum"))


if __name__ == "__main__":  # pragma: no cover - exercised through subprocess tests
    sys.exit(main())
