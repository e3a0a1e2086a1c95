"""The environment's settings: one frozen record built from the ``gymnasium.make`` keywords.

:func:`env_settings` checks every keyword once and turns it into the package's own
objects (a :class:`~flexjoint_mj.scenarios.Scenario`, :class:`~flexjoint_mj.sensors.
SensorSettings`, :class:`~flexjoint_mj.params.PlantParams`, a
:class:`~flexjoint_mj.signals.Disturbance`), so that the single and the vector
environment, and :func:`flexjoint_mj.gym.as_policy`, read the same record.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Mapping
from typing import Any

from flexjoint_mj.closed_loop import DIVERGENCE_NORM
from flexjoint_mj.params import PAPER_PLANT, PlantParams, read_plant_file
from flexjoint_mj.scenarios import Scenario, get_scenario, with_duration
from flexjoint_mj.sensors import SensorSettings, sensor_settings
from flexjoint_mj.signals import Disturbance, as_finite
from flexjoint_mj.uncertainty import STUDY_FIELDS

__all__ = ["RewardWeights", "TerminationLimits", "EnvSettings", "env_settings", "PLANT_CHOICES",
           "OBSERVATION_FIELDS", "FEEDFORWARD_FIELDS"]

PLANT_CHOICES = {"mujoco": "mujoco", "analytic": "twin"}
"""The ``plant`` keyword's choices and the compiled engine each runs on."""

OBSERVATION_FIELDS = ("time_s", "q1_measured", "q2_measured", "qm1_measured", "qm2_measured",
                      "dq1_estimated", "dq2_estimated", "q1_ref", "q2_ref", "dq1_ref", "dq2_ref",
                      "ddq1_ref", "ddq2_ref")
"""The observation's columns (units: s, rad, rad/s, rad/s²), the feed-forward's after."""

FEEDFORWARD_FIELDS = ("u1_feedforward", "u2_feedforward")
"""The two columns added with ``feedforward`` (V)."""

_FEEDFORWARD_MODES = ("flatness", "flatness+start")


def _finite(owner: str, value: Any, *, positive: bool = False) -> float:
    number = as_finite(owner, value)
    if number < 0.0 or (positive and number == 0.0):
        raise ValueError(f"{owner} = {value!r}: must be {'> 0' if positive else '>= 0'}")
    return number


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward ``-(w_e |e|² + w_u |u|² + w_du |Δu|²)`` of each step.

    ``e`` is the tracking error of the true link angles after the step (rad), ``u`` the
    voltage applied over the step and ``Δu`` its change from the previous step's (V; 0
    on the first step of an episode).

    Attributes
    ----------
    error_per_rad2 : float
        ``w_e``, 1/rad². Default 1.
    effort_per_v2 : float
        ``w_u``, 1/V². Default 1e-7: a steady 3 V on both motors weighs as an error of
        1.3e-3 rad, the shipped controllers' tracking error.
    variation_per_v2 : float
        ``w_du``, 1/V². Default 1e-5: a 0.5 V jump between periods weighs as an error
        of 1.6e-3 rad, so chattering costs what it should.
    """

    error_per_rad2: float = 1.0
    effort_per_v2: float = 1e-7
    variation_per_v2: float = 1e-5

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = _finite(f"RewardWeights.{field.name}", getattr(self, field.name))
            object.__setattr__(self, field.name, value)


@dataclasses.dataclass(frozen=True)
class TerminationLimits:
    """Where an episode ends as diverged (``terminated``).

    The package's divergence bound on the state's Euclidean norm applies as everywhere
    (:data:`flexjoint_mj.closed_loop.DIVERGENCE_NORM`); the three limits below end an
    episode earlier, where the arm has left anything a controller should be scored on.

    Attributes
    ----------
    angle_rad : float
        Largest ``|q1|``, ``|q2|`` of the links, rad. Default 2π: a full turn.
    speed_rad_s : float
        Largest ``|dq1|``, ``|dq2|`` of the links, rad/s. Default 50 rad/s, some 50
        times the references' peak speeds.
    current_a : float
        Largest ``|i1|``, ``|i2|``, A. Default 100 A: twice the most a ±40 V drive can
        push through the armature against full back-EMF (2·40 V / 1.6 Ω).
    norm : float
        Bound on the state's Euclidean norm (mixed units). Default the package's.
    """

    angle_rad: float = 2.0 * math.pi
    speed_rad_s: float = 50.0
    current_a: float = 100.0
    norm: float = DIVERGENCE_NORM

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = _finite(f"TerminationLimits.{field.name}", getattr(self, field.name),
                            positive=True)
            object.__setattr__(self, field.name, value)


@dataclasses.dataclass(frozen=True)
class EnvSettings:
    """Everything an environment (single or vector) is built from.

    Attributes
    ----------
    scenario : Scenario
        Reference, initial pose, duration and control period of an episode.
    plant : str
        ``"mujoco"`` or ``"analytic"`` (the reduced model, compiled: the twin).
    sensors : SensorSettings
        What the observation measures; a noisy set draws its noise seed at each reset.
    delay_s : float
        Transport delay of the measurement, s (whole control periods).
    disturbance_v : float
        Amplitude of the paper's pulse train added to each motor voltage, V (0: none).
    plant_params : PlantParams
        The nominal plant: simulated as it is when ``plant_error`` is 0, the centre of
        the draws otherwise.
    model_params : PlantParams
        The model of the observation's feed-forward (what the agent is told the arm
        is): the paper's plant by default, never ``plant_params`` unless given as such.
    plant_error : float
        Each reset draws a plant with the fields of ``plant_error_fields`` scaled by
        independent uniform factors in ``[1 - plant_error, 1 + plant_error]``
        (:func:`flexjoint_mj.uncertainty.draw_plants`); 0: the nominal plant.
    plant_error_fields : tuple of str
        The constants drawn (default :data:`flexjoint_mj.uncertainty.STUDY_FIELDS`).
    rotor_mount : str
        ``"base"`` or ``"link"`` (rotor 2 on link 1, MuJoCo only).
    integrator : str
        ``"auto"``, ``"ark"`` or ``"rk4"``, as the plants take it.
    feedforward : str or None
        The observation's feed-forward: ``"flatness"``, ``"flatness+start"`` or None.
    reward : RewardWeights
        The reward's weights.
    limits : TerminationLimits
        Where an episode terminates.
    render_mode : str or None
        ``"rgb_array"`` or None.
    render_size : tuple of int
        Width and height of a rendered frame, pixels.
    """

    scenario: Scenario
    plant: str = "mujoco"
    sensors: SensorSettings = dataclasses.field(default_factory=SensorSettings)
    delay_s: float = 0.0
    disturbance_v: float = 0.0
    plant_params: PlantParams = PAPER_PLANT
    model_params: PlantParams = PAPER_PLANT
    plant_error: float = 0.0
    plant_error_fields: tuple[str, ...] = STUDY_FIELDS
    rotor_mount: str = "base"
    integrator: str = "auto"
    feedforward: str | None = None
    reward: RewardWeights = dataclasses.field(default_factory=RewardWeights)
    limits: TerminationLimits = dataclasses.field(default_factory=TerminationLimits)
    render_mode: str | None = None
    render_size: tuple[int, int] = (320, 240)

    @property
    def disturbance(self) -> Disturbance | None:
        """The pulse train as the package's loops take it (None without one)."""
        return Disturbance(self.disturbance_v) if self.disturbance_v != 0.0 else None

    @property
    def delay_steps(self) -> int:
        """The delay in control periods."""
        return self.scenario.delay_steps(self.delay_s)

    @property
    def engine(self) -> str:
        """The compiled plant: ``"twin"`` or ``"mujoco"``."""
        return PLANT_CHOICES[self.plant]

    @property
    def observation_fields(self) -> tuple[str, ...]:
        """The observation's column names."""
        return OBSERVATION_FIELDS + (FEEDFORWARD_FIELDS if self.feedforward else ())


def _plant_params(value: Any, name: str = "plant_params") -> PlantParams:
    if value is None:
        return PAPER_PLANT
    if isinstance(value, PlantParams):
        return value
    if isinstance(value, (str, pathlib.Path)):
        return read_plant_file(value)
    raise TypeError(f"{name} is a {type(value).__name__}: give PlantParams, a plant-file "
                    "path (JSON) or None for the paper's plant")


def _feedforward(value: Any) -> str | None:
    if value is None or value is False:
        return None
    if value is True:
        return "flatness"
    if value in _FEEDFORWARD_MODES:
        return value
    raise ValueError(f"feedforward = {value!r}: give True (the flatness feed-forward), False, or "
                     f"one of {', '.join(_FEEDFORWARD_MODES)}")


def _record(cls, value: Any, name: str):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        return cls(**value)
    raise TypeError(f"{name} is a {type(value).__name__}: give {cls.__name__} or a dict of "
                    "its fields")


def env_settings(scenario: str | Scenario = "tracking", *, plant: str = "mujoco",
                 sensors: str | SensorSettings | None = "ideal", delay_s: float = 0.0,
                 disturbance: float = 0.0, plant_params: PlantParams | str | None = None,
                 model_params: PlantParams | str | None = None, plant_error: float = 0.0,
                 plant_error_fields=STUDY_FIELDS,
                 rotor_mount: str = "base", integrator: str = "auto",
                 feedforward: bool | str = False, reward: RewardWeights | Mapping | None = None,
                 limits: TerminationLimits | Mapping | None = None,
                 render_mode: str | None = None, render_size: tuple[int, int] = (320, 240),
                 duration_s: float | None = None) -> EnvSettings:
    """Return the checked settings of the ``gymnasium.make`` keywords.

    Parameters
    ----------
    scenario : str or Scenario
        A registered scenario's name (``setpoint``, ``tracking``, ``sine``) or a Scenario.
    plant : {"mujoco", "analytic"}
        MuJoCo with the motor-electrics layer, or the reduced model (the twin).
    sensors : str, SensorSettings or None
        ``"ideal"``, ``"realistic"``, a sensor-file path, or settings.
    delay_s : float
        Transport delay of the measurement, s.
    disturbance : float
        Amplitude of the paper's pulse train, V (as ``simulate --disturbance``).
    plant_params : PlantParams, str or None
        The nominal plant, or a plant-file path; None: the paper's.
    model_params : PlantParams, str or None
        The model the observation's feed-forward is computed from, or a plant-file
        path; None: the paper's plant (not ``plant_params``: the agent is not handed
        the arm's constants).
    plant_error : float
        Relative spread of the plant drawn at each reset, in [0, 1).
    plant_error_fields : sequence of str
        The constants drawn.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits (``"link"``: MuJoCo only).
    integrator : {"auto", "ark", "rk4"}
        The plant's integrator.
    feedforward : bool or str
        Whether the observation carries the feed-forward of ``model_params`` (True:
        ``"flatness"``; or ``"flatness+start"``).
    reward : RewardWeights or dict, optional
        The reward's weights (default :class:`RewardWeights`).
    limits : TerminationLimits or dict, optional
        The termination limits (default :class:`TerminationLimits`).
    render_mode : {None, "rgb_array"}
        What ``render`` returns.
    render_size : tuple of int
        ``(width, height)`` of a frame, pixels (even, >= 16).
    duration_s : float, optional
        Shortens (or lengthens) the scenario to this many seconds.

    Returns
    -------
    EnvSettings

    Raises
    ------
    ValueError, TypeError
        Naming the keyword that is wrong and what it accepts.
    """
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        raise TypeError(f"scenario is a {type(scenario).__name__}: give a scenario name or "
                        "a flexjoint_mj.scenarios.Scenario")
    if duration_s is not None:
        scenario = with_duration(scenario, _finite("duration_s", duration_s, positive=True))
    if plant not in PLANT_CHOICES:
        raise ValueError(f"plant = {plant!r}: choose one of {', '.join(PLANT_CHOICES)}")
    if rotor_mount not in ("base", "link"):
        raise ValueError(f"rotor_mount = {rotor_mount!r}: choose 'base' or 'link'")
    if rotor_mount == "link" and plant != "mujoco":
        raise ValueError("rotor_mount = 'link' (rotor 2 on link 1) is a MuJoCo model; the "
                         "analytic plant has both rotors on the base: use plant='mujoco'")
    if integrator not in ("auto", "ark", "rk4"):
        raise ValueError(f"integrator = {integrator!r}: choose 'auto', 'ark' or 'rk4'")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode = {render_mode!r}: the environment renders 'rgb_array' "
                         "frames (or None)")
    try:
        width, height = (int(v) for v in render_size)
    except (TypeError, ValueError):
        raise TypeError(f"render_size = {render_size!r}: give (width, height) in pixels") from None
    if min(width, height) < 16 or width % 2 or height % 2:
        raise ValueError(f"render_size = {render_size!r}: both sides even and >= 16 pixels")
    spread = _finite("plant_error", plant_error)
    if not spread < 1.0:
        raise ValueError(f"plant_error = {plant_error!r}: a relative error in [0, 1)")
    if isinstance(sensors, SensorSettings) or sensors is None:
        chosen = sensor_settings(sensors)
    elif isinstance(sensors, (str, pathlib.Path)):
        chosen = sensor_settings(str(sensors))
    else:
        raise TypeError(f"sensors is a {type(sensors).__name__}: give 'ideal', 'realistic', a "
                        "sensor-file path or SensorSettings")
    settings = EnvSettings(
        scenario=scenario, plant=plant, sensors=chosen, delay_s=_finite("delay_s", delay_s),
        disturbance_v=as_finite("disturbance", disturbance),
        plant_params=_plant_params(plant_params),
        model_params=_plant_params(model_params, "model_params"), plant_error=spread,
        plant_error_fields=tuple(plant_error_fields),
        rotor_mount=rotor_mount, integrator=integrator, feedforward=_feedforward(feedforward),
        reward=_record(RewardWeights, reward, "reward"),
        limits=_record(TerminationLimits, limits, "limits"), render_mode=render_mode,
        render_size=(width, height))
    settings.delay_steps  # noqa: B018  (checks the delay against the run now, not at reset)
    if spread > 0.0:
        from flexjoint_mj.uncertainty import draw_plants

        draw_plants(1, spread, 0, settings.plant_params, settings.plant_error_fields)
    return settings
