"""What the command-line programs share: one-line errors, the closed-loop flags.

Every command reports bad input as one line on stderr and exits with status 2,
without a traceback: :class:`OneLineParser` does it for argparse's own errors,
:func:`run_command` for the ``ValueError`` raised by the package's validation and
for a missing or unusable OpenGL backend (``MUJOCO_GL`` is input too). A signal
that ends the command (Ctrl-C, SIGTERM, SIGHUP) gives one line and status
``128 + signal number`` (130 for Ctrl-C).
The scenario flags (``--scenario``, ``--disturbance``, ``--delay``, ``--duration``)
mean the same in ``simulate`` and ``tune``, and the plant flags (``--plant-params``,
``--rotor-mount``) and the sensor flags (``--sensors``, ``--noise-seed``) in
``simulate``, ``tune`` and ``reproduce``, and ``--model-params`` (the plant the
controller believes in) in ``simulate`` and ``tune``, so they are defined once here.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
from collections.abc import Callable

__all__ = [
    "CommandError",
    "OneLineParser",
    "run_command",
    "fail",
    "add_loop_arguments",
    "add_scheduler_argument",
    "check_scheduler",
    "LoopSettings",
    "loop_settings",
    "add_plant_arguments",
    "plant_from_args",
    "add_model_argument",
    "model_from_args",
    "add_sensor_arguments",
    "sensors_from_args",
]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class CommandError(ValueError):
    """Bad command-line input; the message is the whole explanation."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def fail(prog: str, message: str, status: int = EXIT_BAD_INPUT) -> int:
    """Print ``prog: error: message`` as one line on stderr and return ``status``."""
    one_line = " ".join(str(message).split())
    print(f"{prog}: error: {one_line}", file=sys.stderr)
    return status


def run_command(body: Callable[[], int], prog: str) -> int:
    """Run a command's body and turn its failures into exit statuses.

    ``ValueError`` (bad input, including malformed files) gives status 2,
    a missing or unusable rendering backend 2, a failure to write (``OSError``: a
    full disk, a folder that went away) 1, ``KeyboardInterrupt`` 130 and a SIGTERM or
    SIGHUP (:class:`flexjoint_mj.interrupts.Interrupted`) 128 + its number; each with
    one line on stderr and no traceback.

    Parameters
    ----------
    body : callable
        The command's work, returning its exit status.
    prog : str
        The command's name, which starts every message.

    Returns
    -------
    int
        The exit status.
    """
    from flexjoint_mj._gl import RenderingUnavailable
    from flexjoint_mj.interrupts import Interrupted

    try:
        return body()
    except ValueError as error:
        return fail(prog, str(error))
    except RenderingUnavailable as error:
        return fail(prog, str(error))
    except Interrupted as error:
        return fail(prog, f"interrupted by {error}", error.exit_status)
    except KeyboardInterrupt:
        return fail(prog, "interrupted", EXIT_INTERRUPTED)
    except BrokenPipeError:
        # The reader went away (``| head``): stop quietly, as POSIX tools do, and keep
        # Python from complaining again while it flushes stdout at exit.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILURE
    except OSError as error:
        # Outputs are checked before the work, so this is the machine failing under it
        # (a full disk); the output transaction has removed what was staged.
        return fail(prog, f"cannot write: {error}", EXIT_FAILURE)


def _is_scenario(name: str) -> bool:
    """Whether ``name`` is a registered scenario or names a scenario file (``.json``)."""
    from flexjoint_mj.scenarios import scenario_names

    return name in scenario_names() or name.lower().endswith(".json")


def _scenario_choice(text: str) -> str:
    """One ``--scenario`` value: a registered name or a scenario file (``.json``)."""
    from flexjoint_mj.scenarios import scenario_names

    name = text.strip()
    if not _is_scenario(name):
        raise argparse.ArgumentTypeError(
            f"invalid choice: {name!r} (choose from {', '.join(scenario_names())}, or give a "
            "scenario file FILE.json)")
    return name


def _scenario_names(text: str) -> tuple[str, ...]:
    from flexjoint_mj.scenarios import scenario_names

    names = tuple(name.strip() for name in text.split(","))
    known = scenario_names()
    for name in names:
        if not _is_scenario(name):
            raise argparse.ArgumentTypeError(
                f"unknown scenario {name!r} (choose from {', '.join(known)}, or several "
                "separated by commas, or scenario files FILE.json)")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"{text!r} names a scenario twice")
    return names


def add_scenario_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """Add an optional ``--scenario NAME|FILE.json`` (one scenario) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    help_text : str
        What the scenario is for in this command.
    """
    parser.add_argument("--scenario", metavar="NAME|FILE.json", type=_scenario_choice,
                        default=None, help=help_text)


def add_loop_arguments(parser: argparse.ArgumentParser, *, default_scenario: str | None = None,
                       several: bool = False) -> None:
    """Add ``--scenario``, ``--disturbance``, ``--delay`` and ``--duration`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    default_scenario : str or None
        The scenario when the flag is absent; None makes it required.
    several : bool
        Accept a comma-separated list of scenarios (``--scenario a,b``).
    """
    from flexjoint_mj.scenarios import STARTS, scenario_names

    if several:
        parser.add_argument(
            "--scenario", metavar="NAME[,NAME...]", type=_scenario_names,
            default=(default_scenario,) if default_scenario else None,
            required=default_scenario is None,
            help=f"scenario(s) whose cost is minimised, of {', '.join(scenario_names())} or "
                 "scenario files FILE.json" + (f" (default {default_scenario})"
                                               if default_scenario else ""),
        )
    else:
        parser.add_argument(
            "--scenario", metavar="NAME|FILE.json", type=_scenario_choice,
            default=default_scenario, required=default_scenario is None,
            help=f"scenario to run, of {', '.join(scenario_names())}, or a scenario file "
                 "(identify --design writes them)" + (f" (default {default_scenario})"
                                                      if default_scenario else ""),
        )
    parser.add_argument(
        "--start", choices=STARTS, default=None,
        help="how the arm starts at the scenario's first pose: at rest with relaxed springs, "
             "or holding it against gravity (default: the scenario's own, rest)",
    )
    parser.add_argument(
        "--disturbance", metavar="VOLTS", type=float, default=0.0,
        help="amplitude of the paper's pulse train added to each motor voltage "
             "(period 2 s, first pulse at 0.7 s, width 30 %%; Simulation 4); default 0",
    )
    parser.add_argument(
        "--delay", metavar="SECONDS", type=float, default=0.0,
        help="transport delay of the measured angles and speeds (Simulation 5); default 0",
    )
    parser.add_argument(
        "--duration", metavar="SECONDS", type=float, default=None,
        help="length of the run (default: the scenario's, 10 s)",
    )


def add_scheduler_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--scheduler local|ADDRESS`` (run the batches on a Dask cluster) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.add_argument(
        "--scheduler", metavar="local|ADDRESS", default=None,
        help="run the twin's batches on a Dask cluster: 'local' starts one worker process "
             "per core here, an address (tcp://host:8786) joins a running dask scheduler; "
             "the results are the same bit for bit (default: in this process; needs "
             "pip install -e \".[cluster]\")",
    )


def check_scheduler(args: argparse.Namespace) -> None:
    """Refuse ``--scheduler`` in one line, before any work, if Dask is not installed."""
    if getattr(args, "scheduler", None) is None:
        return
    if not args.scheduler.strip():
        raise CommandError("--scheduler: give 'local' or a scheduler address such as "
                           "tcp://host:8786")
    from flexjoint_mj.cluster import require_dask

    try:
        require_dask()
    except ValueError as error:
        raise CommandError(str(error)) from None


@dataclasses.dataclass(frozen=True)
class LoopSettings:
    """The closed-loop set-up the flags describe.

    Attributes
    ----------
    scenarios : tuple of Scenario
        The scenario(s), with the duration and start overrides applied.
    disturbance : object or None
        :class:`flexjoint_mj.signals.Disturbance`, or None for none.
    delay_s : float
        Transport delay of the measurement, s.
    """

    scenarios: tuple
    disturbance: object | None
    delay_s: float

    @property
    def scenario(self):
        """The first (for most commands the only) scenario."""
        return self.scenarios[0]


def loop_settings(args: argparse.Namespace) -> LoopSettings:
    """Validate the loop flags and return the settings; ``ValueError`` names the flag."""
    from flexjoint_mj.scenario_files import resolve_scenario
    from flexjoint_mj.scenarios import with_duration, with_start
    from flexjoint_mj.signals import Disturbance

    names = (args.scenario,) if isinstance(args.scenario, str) else tuple(args.scenario)
    scenarios = []
    for name in names:
        try:
            scenario = resolve_scenario(name)
        except ValueError as error:
            raise CommandError(f"--scenario: {error}") from None
        if args.duration is not None:
            try:
                scenario = with_duration(scenario, args.duration)
            except ValueError as error:
                raise CommandError(f"--duration {args.duration}: {error}") from None
        if getattr(args, "start", None) is not None:
            scenario = with_start(scenario, args.start)
        try:
            scenario.delay_steps(args.delay)
        except ValueError as error:
            raise CommandError(f"--delay {args.delay}: {error}") from None
        scenarios.append(scenario)
    if not math.isfinite(args.disturbance):
        raise CommandError(f"--disturbance {args.disturbance}: must be a finite voltage")
    disturbance = Disturbance(args.disturbance) if args.disturbance != 0.0 else None
    disturbance = _with_scenario_voltage(scenarios, disturbance)
    return LoopSettings(scenarios=tuple(scenarios), disturbance=disturbance,
                        delay_s=float(args.delay))


@dataclasses.dataclass(frozen=True)
class _AddedVoltage:
    """A scenario file's open-loop voltages plus the pulse disturbance, if any."""

    scenario_voltage: object
    pulses: object | None

    @property
    def amplitude_v(self) -> float:
        return 0.0 if self.pulses is None else self.pulses.amplitude_v

    def voltage(self, t):
        added = self.scenario_voltage.voltage(t)
        return added if self.pulses is None else added + self.pulses.voltage(t)

    def to_dict(self) -> dict:
        return {"scenario_voltage": True,
                "pulses": None if self.pulses is None else self.pulses.to_dict()}


def _with_scenario_voltage(scenarios: list, disturbance):
    """Join an open-loop scenario file's voltages to the disturbance (one scenario only)."""
    driven = [s for s in scenarios if getattr(s, "input_voltage", None) is not None]
    if not driven:
        return disturbance
    if len(scenarios) > 1:
        raise CommandError(f"--scenario: {driven[0].name} drives the motors open loop; run it "
                           "alone, not beside other scenarios")
    return _AddedVoltage(driven[0].input_voltage, disturbance)


def input_files(args: argparse.Namespace) -> list[tuple[str, pathlib.Path]]:
    """Return ``(flag, path)`` of the files the scenario, plant and sensor flags read.

    A command passes them to its :class:`~flexjoint_mj.outputs.OutputTransaction`, so
    that an output naming one of them is refused before any work instead of
    overwriting what the command reads. Named scenarios and sensor presets read no file.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed flags (``--scenario``, ``--plant-params``, ``--sensors``, as present).

    Returns
    -------
    list of (str, pathlib.Path)
    """
    found = []
    scenario = getattr(args, "scenario", None)
    names = (scenario,) if isinstance(scenario, str) else tuple(scenario or ())
    found += [("--scenario", pathlib.Path(name)) for name in names
              if name.lower().endswith(".json")]
    if getattr(args, "plant_params", None) is not None:
        found.append(("--plant-params", pathlib.Path(args.plant_params)))
    sensors = getattr(args, "sensors", None)
    if sensors is not None and pathlib.Path(sensors).is_file():
        found.append(("--sensors", pathlib.Path(sensors)))
    return found


def add_plant_arguments(parser: argparse.ArgumentParser, *, rotor_mount: bool = True) -> None:
    """Add ``--plant-params`` (and ``--rotor-mount``) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    rotor_mount : bool
        Also offer ``--rotor-mount``.
    """
    parser.add_argument(
        "--plant-params", metavar="FILE.json", type=pathlib.Path, default=None,
        help="the robot's constants: a JSON object of PlantParams fields, pairs as "
             "[joint 1, joint 2]; fields left out keep the paper's values "
             "(docs/file-formats.md; default: the paper's plant)")
    if rotor_mount:
        parser.add_argument(
            "--rotor-mount", choices=("base", "link"), default="base",
            help="where rotor 2 sits: on the base (the reduced model, default) or on "
                 "link 1 at the elbow (MuJoCo only)")


def plant_from_args(args: argparse.Namespace):
    """Return the :class:`~flexjoint_mj.params.PlantParams` of ``--plant-params``.

    The paper's plant without the flag; a bad file raises :class:`CommandError` in
    one line naming the flag, the file and what is wrong. It is the simulated plant
    only: no controller is given its constants (``--model-params`` sets what the
    controller believes in).
    """
    return _plant_file("--plant-params", getattr(args, "plant_params", None))


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--model-params FILE.json``, the plant the controller believes in, to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.add_argument(
        "--model-params", metavar="FILE.json", type=pathlib.Path, default=None,
        help="the plant the controller believes in (its feed-forward, planned start and "
             "observer), a plant file as --plant-params reads it; default the "
             "controller's own model (a parameter file's \"model\"; without one the "
             "paper's plant), never --plant-params")


def model_from_args(args: argparse.Namespace):
    """Return the :class:`~flexjoint_mj.params.PlantParams` of ``--model-params``, or None.

    None without the flag (the controller keeps its own model); a bad file raises
    :class:`CommandError` in one line naming the flag, the file and what is wrong.
    """
    path = getattr(args, "model_params", None)
    return None if path is None else _plant_file("--model-params", path)


def _plant_file(flag: str, path):
    """The plant file ``path`` given to ``flag`` (the paper's plant for None)."""
    from flexjoint_mj.params import PAPER_PLANT, read_plant_file

    if path is None:
        return PAPER_PLANT
    try:
        return read_plant_file(path)
    except ValueError as error:
        reason = str(error).removeprefix(f"plant file {path}: ")
        raise CommandError(f"{flag} {path}: {reason}") from None


def add_sensor_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--sensors ideal|realistic|FILE.json`` and ``--noise-seed N`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.add_argument(
        "--sensors", metavar="ideal|realistic|FILE.json", default="ideal",
        help="what the controller measures: the exact state (ideal, default, the paper's), "
             "a representative encoder set (realistic: 17-bit links, 16384-count motors, "
             "a 100 Hz filtered speed), or a sensor file (docs/file-formats.md)")
    parser.add_argument(
        "--noise-seed", metavar="N", type=int, default=None,
        help="seed of the sensors' angle noise (default: the sensor file's, else 0); "
             "recorded with the sensors even when they add no noise")


def sensors_from_args(args: argparse.Namespace):
    """Return the :class:`~flexjoint_mj.sensors.SensorSettings` of the sensor flags.

    Ideal sensors without the flags; a bad value or file raises :class:`CommandError`
    in one line naming the flag, the value or file and what is wrong.
    """
    from flexjoint_mj.sensors import SENSOR_PRESETS, sensor_settings

    choice = getattr(args, "sensors", "ideal")
    seed = getattr(args, "noise_seed", None)
    if seed is not None and seed < 0:
        raise CommandError(f"--noise-seed {seed}: give a whole number >= 0")
    presets = ", ".join(SENSOR_PRESETS)
    if not choice.strip():
        raise CommandError(f"--sensors: give one of {presets} or a sensor file (.json)")
    if choice not in SENSOR_PRESETS and not pathlib.Path(choice).is_file():
        raise CommandError(f"--sensors {choice}: neither a preset ({presets}) nor an "
                           "existing sensor file")
    try:
        return sensor_settings(choice, noise_seed=seed)
    except ValueError as error:
        reason = str(error).removeprefix(f"{pathlib.Path(choice)}: ")
        raise CommandError(f"--sensors {choice}: {reason}") from None
