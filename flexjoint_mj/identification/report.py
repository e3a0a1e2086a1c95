"""The identification report: Markdown and PNG figures in a folder.

``identify --report DIR`` writes ``DIR/report.md`` with each estimate and its 95 %
interval, the correlation matrix, what the data cannot separate and what combination
they determine, the residuals, and the fit against a held-out run; the figures
``DIR/residuals.png``, ``DIR/correlation.png`` and ``DIR/validation.png`` beside it.
"""

from __future__ import annotations

import dataclasses
import platform

import numpy as np

from flexjoint_mj.identification.fit import Identification
from flexjoint_mj.identification.runs import RunData

__all__ = ["Validation", "validate", "report_files", "write_report"]

FIGURES = ("residuals.png", "correlation.png", "validation.png")


def report_files() -> tuple[str, ...]:
    """Return the names of the files a report folder receives."""
    return ("report.md",) + FIGURES


@dataclasses.dataclass(frozen=True, eq=False)
class Validation:
    """The identified plant's replay of a run it was not fitted to.

    Attributes
    ----------
    run : RunData
        The held-out run.
    simulated : ndarray, shape (N + 1, 4)
        Replayed link and rotor angles, rad.
    rms_rad : ndarray, shape (2,)
        RMS of the link-angle error (replayed - measured), rad.
    """

    run: RunData
    simulated: np.ndarray
    rms_rad: np.ndarray


def validate(identification: Identification, run: RunData, *, plant: str = "twin",
             rotor_mount: str = "base") -> Validation:
    """Replay a held-out run on the identified plant and compare its link angles.

    Parameters
    ----------
    identification : Identification
        The result.
    run : RunData
        A run not used in the fit.
    plant : {"twin", "mujoco"}
        What the replay runs on.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits.

    Returns
    -------
    Validation
    """
    from flexjoint_mj.identification.rollout import (
        RecordedVoltage,
        recorded_scenario,
        rollout_batch,
    )

    current0 = None if run.current is None else run.current[0]
    scenario = recorded_scenario(run.name, run.duration_s, run.period_s, run.q_measured[0],
                                 run.qm_measured[0], current0)
    voltage = RecordedVoltage(run.time_s - run.time_s[0], run.voltage)
    state = rollout_batch([identification.plant], scenario, voltage, plant=plant,
                          rotor_mount=rotor_mount)[0]
    error = state[:, 0:2] - run.q_measured
    return Validation(run=run, simulated=state[:, 0:4],
                      rms_rad=np.sqrt(np.mean(error**2, axis=0)))


def _figure(width_in: float, height_in: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout="constrained")


def _residual_figure(identification: Identification, runs: list[RunData]):
    figure = _figure(9.0, 6.0)
    channels = identification.channels
    axes = figure.subplots(len(channels), 1, sharex=True)
    for run, residual in zip(runs, identification.residuals, strict=True):
        t = run.time_s - run.time_s[0]
        for c, ax in enumerate(axes):
            ax.plot(t, residual[:, c], lw=0.5, label=run.name if c == 0 else None)
            ax.set_ylabel(channels[c], fontsize=7)
            ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    figure.suptitle("Residuals at the optimum (simulated - measured; rad, A)", fontsize=9)
    return figure


def _correlation_figure(identification: Identification):
    figure = _figure(6.5, 5.5)
    ax = figure.subplots()
    image = ax.imshow(identification.correlation, vmin=-1.0, vmax=1.0, cmap="RdBu_r")
    labels = identification.terms.labels
    ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=6)
    ax.set_yticks(range(len(labels)), labels, fontsize=6)
    figure.colorbar(image, ax=ax, shrink=0.8)
    ax.set_title("Correlation of the estimates", fontsize=9)
    return figure


def _validation_figure(validation: Validation):
    figure = _figure(9.0, 5.0)
    axes = figure.subplots(2, 2, sharex=True)
    run = validation.run
    t = run.time_s - run.time_s[0]
    for joint in range(2):
        top, bottom = axes[0, joint], axes[1, joint]
        top.plot(t, run.q_measured[:, joint], lw=0.8, label="measured")
        top.plot(t, validation.simulated[:, joint], lw=0.8, ls="--", label="identified plant")
        top.set_ylabel(f"q{joint + 1} (rad)")
        bottom.plot(t, validation.simulated[:, joint] - run.q_measured[:, joint], lw=0.6)
        bottom.set_ylabel(f"error q{joint + 1} (rad)")
        bottom.set_xlabel("time (s)")
        top.legend(fontsize=7)
    figure.suptitle(f"Held-out run {run.name}: its voltages replayed on the identified plant; "
                    f"RMS {validation.rms_rad[0]:.3g}, {validation.rms_rad[1]:.3g} rad",
                    fontsize=9)
    return figure


def _markdown(identification: Identification, runs: list[RunData],
              validation: Validation | None, not_fitted: list[str], command: str) -> str:
    result = identification
    terms = result.terms
    lines = ["# Identification report", "",
             f"Command: `{command}`", "",
             f"Runs fitted: {', '.join(run.name for run in runs)} "
             f"({sum(run.duration_s for run in runs):.1f} s); channels compared: "
             f"{', '.join(result.channels)}. Solver: {result.solver}, {result.iterations} "
             f"Jacobians, {result.rollouts} rollouts, {result.wall_seconds:.1f} s "
             f"({platform.machine()}, Python {platform.python_version()}).", "",
             "## Estimates", "",
             "| constant | start (linear) | estimate | 95 % interval | ± relative |",
             "|---|---|---|---|---|"]
    starts = terms.values(result.start)
    for label, start, value, low, high in zip(terms.labels, starts, result.estimates,
                                              result.lower, result.upper, strict=True):
        relative = (high - low) / 2.0 / abs(value) if value else float("inf")
        lines.append(f"| {label} | {start:.6g} | {value:.7g} | [{low:.7g}, {high:.7g}] | "
                     f"{100.0 * relative:.2g} % |")
    cov = result.covariance
    lines += ["", f"Intervals: the sandwich covariance over {cov.blocks} blocks of "
              f"{cov.block_samples} samples (the residuals' correlation in time), Student's t "
              f"quantile {cov.t_quantile:.3f}; the variance came out "
              f"{np.min(cov.colour_factor):.2g}-{np.max(cov.colour_factor):.2g} times the "
              "white-noise formula's.", ""]
    lines += ["## What the data cannot separate", ""]
    check = result.identifiability
    if not_fitted:
        lines.append("Not identifiable from these runs, kept at the base plant's value: "
                     + ", ".join(not_fitted) + ".")
        lines.append("")
    if check.weak_directions:
        lines += ["Directions of the constants (relative changes) along which the outputs "
                  "barely move, with the half-width the data leave along each:", ""]
        for weak in check.weak_directions:
            parts = ", ".join(f"{k} {v:+.3f}" for k, v in weak["terms"].items())
            extra = (f"; the data determine {weak['determined']}" if weak["determined"]
                     else "")
            lines.append(f"- ±{weak['half_width']:.3g}: {parts}{extra}")
    else:
        lines.append("Every fitted constant is determined on its own (no direction of the "
                     "constants leaves the outputs unmoved within 5 %).")
    if result.terms.size and "current1" not in result.channels:
        if all(run.current is not None for run in runs):
            lines += ["", "The recorded currents gave the first state but were not compared: "
                      "no armature constant (R, L, Km, Kb) was fitted, and a replay's "
                      "currents follow the model only to milliamperes, while the angles "
                      "determine the mechanical constants."]
        lines += ["", "From the angles alone, Km and Kb enter only as Km/R and "
                  "B·R/Km + Kb (the armature's 0.6 ms lag apart), so they are not fitted "
                  "apart; give them from the datasheet."]
    lines += ["", "## Correlation", "", "![correlation](correlation.png)", "",
              "| | " + " | ".join(terms.labels) + " |",
              "|---|" + "---|" * terms.size]
    for label, row in zip(terms.labels, result.correlation, strict=True):
        lines.append(f"| {label} | " + " | ".join(f"{v:+.2f}" for v in row) + " |")
    lines += ["", "## Residuals", "", "RMS per run and channel (rad, A):", "",
              "| run | " + " | ".join(result.channels) + " |",
              "|---|" + "---|" * len(result.channels)]
    for run, row in zip(runs, result.residual_rms, strict=True):
        lines.append(f"| {run.name} | " + " | ".join(f"{v:.3g}" for v in row) + " |")
    lines += ["", "![residuals](residuals.png)", "", "## Held-out run", ""]
    if validation is None:
        lines.append("No held-out run was given (give two runs or more: the last is held "
                     "out, or --validate RUN).")
    else:
        lines += [f"Run {validation.run.name}, not fitted: its voltages replayed on the "
                  f"identified plant give link angles within {validation.rms_rad[0]:.3g} and "
                  f"{validation.rms_rad[1]:.3g} rad RMS of the measured ones.", "",
                  "![validation](validation.png)"]
    return "\n".join(lines) + "\n"


def write_report(paths: dict, identification: Identification, runs: list[RunData],
                 validation: Validation | None, not_fitted: list[str], command: str) -> None:
    """Write the report's Markdown and figures to the given paths.

    Parameters
    ----------
    paths : dict of str to path
        Destination of each of :func:`report_files`.
    identification : Identification
        The result.
    runs : list of RunData
        The fitted runs.
    validation : Validation or None
        The held-out run's replay.
    not_fitted : list of str
        Terms left out as not identifiable.
    command : str
        The command line, for the record.
    """
    from flexjoint_mj.atomic import atomic_write
    from flexjoint_mj.plots import save_figure

    save_figure(_residual_figure(identification, runs), paths["residuals.png"], dpi=90)
    save_figure(_correlation_figure(identification), paths["correlation.png"], dpi=90)
    if validation is not None:
        save_figure(_validation_figure(validation), paths["validation.png"], dpi=90)
    else:
        figure = _figure(4.0, 1.0)
        figure.text(0.5, 0.5, "no held-out run", ha="center", va="center")
        save_figure(figure, paths["validation.png"], dpi=60)
    with atomic_write(paths["report.md"], "w") as handle:
        handle.write(_markdown(identification, runs, validation, not_fitted, command))
