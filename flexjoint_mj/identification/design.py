"""Excitation design: a safe closed-loop experiment from which every default constant
can be identified, with the intervals it is expected to give.

The experiment is a reference for a shipped controller (the deployable PD of the
tracking set, flatness feed-forward with the planned start and the adaptive
correction): per joint a multisine (:class:`~flexjoint_mj.scenario_files.MultisinePath`)
about a pose where gravity pulls each link back towards it when it is pushed away
(link 1 below the horizontal), so that an open-loop replay of the recorded voltages
(which the output-error fit runs) stays near the recording instead of falling away.
The frequencies are spread over a decade and a half on each joint and interleaved
between the joints, so that the two joints' responses are not confounded:

- the lowest ones (0.1-0.5 Hz) carry the large, slow swings that separate gravity
  (masses) from inertia and the viscous from the Coulomb friction (every component
  reverses the speed, twice per period);
- the middle ones (1-3 Hz) load the springs dynamically (stiffness, link inertias);
- the highest ones (5-9 Hz, small) accelerate the rotors (rotor inertia and damping).

Each component has the same speed amplitude (amplitude ∝ 1/f), and Schroeder's phases
(Schroeder 1970, IEEE Trans. Inf. Theory 16(1)) keep the sum's peak low. The design
is simulated on the nominal plant through the sensors it will be recorded with; its
amplitudes are scaled down until the voltages stay within 80 % of the limit and the
angles within the chosen range. The Jacobian of the replay at the nominal plant then
gives the Fisher information (the channels weighted by their measurement floors), its
condition number and the expected 95 % half-widths.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from flexjoint_mj.identification.fit import OutputError, _term_information
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import DEFAULT_CANDIDATES, Terms, terms_of
from flexjoint_mj.identification.runs import RunData
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.scenario_files import FileScenario, MultisinePath
from flexjoint_mj.scenarios import JointReference
from flexjoint_mj.sensors import REALISTIC, SensorSettings

__all__ = ["Design", "DesignSettings", "design_experiment", "assess_experiment",
           "multisine_reference"]

_FREQUENCIES_HZ = ((0.11, 0.29, 0.71, 1.9),  # Hz, joint 1
                   (0.17, 0.41, 1.1, 2.6))  # Hz, joint 2


@dataclasses.dataclass(frozen=True)
class DesignSettings:
    """What the excitation must respect.

    Attributes
    ----------
    duration_s : float
        Length of the experiment, s.
    q_low_rad, q_high_rad : tuple of float
        The angle range of each link, rad: the reference's centre is the middle.
    speed_rad_s : float
        Speed amplitude of each sinusoid, rad/s, before scaling for safety.
    voltage_fraction : float
        Fraction of the voltage limit the nominal run may reach.
    fade_s : float
        Fade-in of the multisines, s.
    controller : str
        The shipped controller kind that runs the experiment.
    tuned_for : str
        The shipped tuning set it comes from.
    """

    duration_s: float = 30.0  # s
    q_low_rad: tuple[float, float] = (-1.2, -0.6)  # rad: link 1 below the horizontal
    q_high_rad: tuple[float, float] = (-0.2, 0.6)  # rad
    # rad/s per component: the largest that keeps the tracking PD's voltages within 80 %
    # of the limit on the paper's plant (0.16 rad/s needed four amplitude trials).
    speed_rad_s: float = 0.066
    voltage_fraction: float = 0.8
    fade_s: float = 1.0  # s
    controller: str = "pd"
    tuned_for: str = "tracking"


@dataclasses.dataclass(frozen=True, eq=False)
class Design:
    """A designed experiment and what it is expected to give.

    Attributes
    ----------
    scenario : FileScenario
        The experiment (write it with :func:`flexjoint_mj.scenario_files.write_scenario_file`).
    labels : tuple of str
        The constants it was designed for.
    half_width : ndarray
        Their expected relative 95 % half-widths (white measurement at the floors).
    condition_number : float
        Of the information matrix of the relative constants.
    peak_voltage_v : ndarray, shape (2,)
        Nominal run's peak applied voltages, V.
    q_range_rad : ndarray, shape (2, 2)
        Nominal run's ``[[min q1, min q2], [max q1, max q2]]``, rad.
    amplitude_scale : float
        The factor applied to the amplitudes for safety.
    """

    scenario: FileScenario
    labels: tuple[str, ...]
    half_width: np.ndarray
    condition_number: float
    peak_voltage_v: np.ndarray
    q_range_rad: np.ndarray
    amplitude_scale: float


def multisine_reference(settings: DesignSettings, scale: float = 1.0) -> JointReference:
    """Return the multisine reference of the settings, amplitudes times ``scale``.

    Parameters
    ----------
    settings : DesignSettings
        The design's settings.
    scale : float
        Factor on every amplitude.

    Returns
    -------
    JointReference
    """
    paths = []
    for joint, frequencies in enumerate(_FREQUENCIES_HZ):
        count = len(frequencies)
        centre = 0.5 * (settings.q_low_rad[joint] + settings.q_high_rad[joint])
        amplitudes = tuple(scale * settings.speed_rad_s / (2.0 * math.pi * f)
                           for f in frequencies)
        phases = tuple(-math.pi * k * (k - 1) / count for k in range(1, count + 1))
        paths.append(MultisinePath(offset_rad=centre, amplitudes_rad=amplitudes,
                                   frequencies_hz=frequencies, phases_rad=phases,
                                   fade_s=settings.fade_s))
    return JointReference(*paths)


def _scenario(settings: DesignSettings, scale: float) -> FileScenario:
    reference = multisine_reference(settings, scale)
    q0 = tuple(float(v) for v in reference(np.array([0.0]))[0][0])
    return FileScenario(
        name="excitation", duration_s=settings.duration_s, q0=q0, start="holding",
        description=(f"Identification experiment: multisines about q = ({q0[0]:.3g}, "
                     f"{q0[1]:.3g}) rad under the shipped {settings.controller.upper()} "
                     f"({settings.tuned_for} set), {settings.duration_s:g} s"),
        reference=reference, tuned_for=settings.tuned_for)


def _record(scenario, nominal: PlantParams, sensors: SensorSettings, controller, tuned_for):
    """Simulate an experiment on the nominal plant; return the result and its run data."""
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    driven = getattr(scenario, "input_voltage", None)
    if driven is None:
        batch = ControllerBatch.from_controllers([shipped_controller(controller, tuned_for)])
    else:
        batch = ControllerBatch("pd", np.zeros((1, 4)))  # open loop: only the voltages
    # The controller believes in its own model, as simulate runs it on the arm later.
    result = simulate_batch(batch, scenario, params=nominal, record=True, sensors=sensors,
                            disturbance=driven)
    state, voltage = result.state[0], result.voltage[0]
    sensed = result.sensed[0] if result.sensed is not None else state[:, 0:4]
    run = RunData(name=scenario.name, time_s=result.time_s, voltage=voltage,
                  q_measured=sensed[:, 0:2], qm_measured=sensed[:, 2:4],
                  current=state[:, 8:10])
    return result, run


def _information(run: RunData, nominal: PlantParams, sensors: SensorSettings, fields):
    """Expected relative 95 % half-widths and the condition number for one run."""
    terms = Terms(terms_of(fields), nominal)
    problem = OutputError([run], terms, MeasurementModel.from_sensors(sensors))
    z = problem.start(nominal)
    _, jacobian = problem.jacobian(z)
    information = _term_information(jacobian, z, terms.size)
    half = 1.96 * np.sqrt(np.maximum(np.diag(np.linalg.pinv(information)), 0.0))
    return terms.labels, half, float(np.linalg.cond(information))


def _figures(result):
    state, voltage = result.state[0], result.voltage[0]
    q = state[:, 0:2]
    return (bool(result.failed[0]), np.max(np.abs(voltage), axis=0),
            np.array([q.min(axis=0), q.max(axis=0)]))


def assess_experiment(scenario, *, nominal: PlantParams = PAPER_PLANT,
                      sensors: SensorSettings = REALISTIC, fields=DEFAULT_CANDIDATES,
                      controller: str = "pd") -> Design:
    """Return what an existing experiment is expected to give, without changing it.

    Parameters
    ----------
    scenario : Scenario
        A named scenario or a scenario file's (closed-loop reference or open-loop
        voltages).
    nominal : PlantParams
        The plant it is simulated on (and the controller's model).
    sensors : SensorSettings
        How it will be recorded.
    fields : sequence of str
        The constants to assess.
    controller : str
        The shipped kind that runs a closed-loop reference (its ``tuned_for`` set,
        else the scenario's own name, else the tracking set).

    Returns
    -------
    Design
        ``amplitude_scale`` is 1: the experiment as given.
    """
    from flexjoint_mj.scenario_files import FileScenario

    tuned_for = getattr(scenario, "tuned_for", None) or (
        scenario.name if not isinstance(scenario, FileScenario) else "tracking")
    result, run = _record(scenario, nominal, sensors, controller, tuned_for)
    failed, peak, q_range = _figures(result)
    labels, half, condition = _information(run, nominal, sensors, fields)
    meta = _meta(controller, tuned_for, sensors, 1.0, labels, half, condition, peak, q_range,
                 None)
    if not isinstance(scenario, FileScenario):
        scenario = FileScenario(name=scenario.name, description=scenario.description,
                                duration_s=scenario.duration_s,
                                control_period_s=scenario.control_period_s, q0=scenario.q0,
                                reference=scenario.reference, start=scenario.start,
                                tuned_for=tuned_for)
    scenario = dataclasses.replace(scenario, meta={**dict(scenario.meta), **meta})
    return Design(scenario=scenario, labels=labels, half_width=half,
                  condition_number=condition, peak_voltage_v=peak, q_range_rad=q_range,
                  amplitude_scale=1.0)


def _meta(controller, tuned_for, sensors, scale, labels, half, condition, peak, q_range,
          angle_range) -> dict:
    return {"produced_by": "python -m flexjoint_mj.identify --design",
            "controller": controller, "tuned_for": tuned_for, "sensors": sensors.to_dict(),
            "amplitude_scale": scale, "designed_for": list(labels),
            "expected_half_width_95": dict(zip(labels, half.tolist(), strict=True)),
            "condition_number": condition, "peak_voltage_v": peak.tolist(),
            "q_range_rad": q_range.tolist(), "angle_range_rad": angle_range}


def design_experiment(settings: DesignSettings | None = None, *,
                      nominal: PlantParams = PAPER_PLANT,
                      sensors: SensorSettings = REALISTIC, fields=DEFAULT_CANDIDATES,
                      callback: Callable[[dict], None] | None = None) -> Design:
    """Return a safe excitation experiment and its expected identification figures.

    Parameters
    ----------
    settings : DesignSettings, optional
        Duration, angle range, amplitudes.
    nominal : PlantParams
        The plant the design is simulated on (and the controller's model).
    sensors : SensorSettings
        How the experiment will be recorded.
    fields : sequence of str
        The constants to design for.
    callback : callable, optional
        Called with ``{"stage", "scale", "peak_voltage_v"}`` per trial.

    Returns
    -------
    Design

    Raises
    ------
    ValueError
        If no amplitude keeps the run within the limits.
    """
    settings = DesignSettings() if settings is None else settings
    low, high = np.array(settings.q_low_rad), np.array(settings.q_high_rad)
    scale = 1.0
    for _ in range(_TRIALS):
        scenario = _scenario(settings, scale)
        result, run = _record(scenario, nominal, sensors, settings.controller,
                              settings.tuned_for)
        failed, peak, q_range = _figures(result)
        within = (not failed and np.all(peak <= settings.voltage_fraction
                                        * nominal.voltage_limit)
                  and np.all(q_range[0] >= low) and np.all(q_range[1] <= high))
        if callback is not None:
            callback({"stage": "design", "scale": scale, "peak_voltage_v": peak.tolist()})
        if within:
            break
        scale *= _SHRINK
    else:
        raise ValueError("no amplitude of the multisines keeps the nominal run within "
                         f"{settings.voltage_fraction:.0%} of the voltage limit and the angle "
                         "range; widen the range")
    labels, half, condition = _information(run, nominal, sensors, fields)
    meta = _meta(settings.controller, settings.tuned_for, sensors, scale, labels, half,
                 condition, peak, q_range, [list(settings.q_low_rad), list(settings.q_high_rad)])
    scenario = dataclasses.replace(scenario, meta=meta)
    return Design(scenario=scenario, labels=labels, half_width=half,
                  condition_number=condition, peak_voltage_v=peak, q_range_rad=q_range,
                  amplitude_scale=scale)


_TRIALS = 10  # amplitude trials, each 0.8 times the last (down to 0.13)
_SHRINK = 0.8
