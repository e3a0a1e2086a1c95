"""The measurement model of a recorded run: what separates a reading from the truth.

An encoder of ``n`` counts per revolution reads ``Δ round(θ / Δ)``, ``Δ = 2π / n``
(:mod:`flexjoint_mj.sensors`). While a shaft moves over many counts the rounding error
is close to uniform on ``[-Δ/2, Δ/2]``, variance ``Δ²/12``; while it rests it is one
fixed value, so the errors are correlated in time. Added noise (if the sensors have
any) adds its variance. These give each channel's *floor*, the smallest residual
standard deviation a correct model can reach; the fit weights each channel by the
larger of its floor and its own residual (model error is real too), and the
intervals take the residuals' correlation in time into account
(:mod:`flexjoint_mj.identification.covariance`), so the quantisation is modelled,
not averaged away as if white. The speed filter of a sensor set plays no part: a run
file holds angles, and the fit differentiates nothing it compares.

A current channel has a second floor, the replay's own: the adaptive integration
(:mod:`flexjoint_mj.integration`) holds a replay's angles far inside the encoders'
resolution but leaves the currents' error uncontrolled (the motors filter it before it
reaches an angle), so a replayed current is only as good as :data:`REPLAY_CURRENT_A`,
and it changes by milliamperes where a small change of the constants changes the
integrator's steps. The current floor is the sensor's and the replay's together.
"""

from __future__ import annotations

import dataclasses
import math

from flexjoint_mj.sensors import SensorSettings

__all__ = ["MeasurementModel", "CURRENT_FLOOR_A", "EXACT_FLOOR_RAD", "REPLAY_CURRENT_A"]

CURRENT_FLOOR_A = 1e-3  # A: a current sensor's resolution class (a 12-bit ADC over ±2 A)
REPLAY_CURRENT_A = 4e-3
"""A: RMS error of a replay's currents against the model's exact solution. Measured on the
30 s designed excitation of the recovery study's 20 plants, the adaptive replay against
a 20 µs RK4 one (whose currents agree with a 5 µs one to 1e-9 A): 2.7-7.1 mA RMS per
motor, mean 4.3 mA, peaks of 0.03-0.1 A (the link angles meanwhile within 2-7e-7 rad
RMS, the rotor angles 1.3-3.8e-5 rad, both inside their encoders' floors)."""
EXACT_FLOOR_RAD = 1e-9  # rad: an "exact" angle still carries float rounding of a log


def _floor(counts_per_rev: int | None, noise_rad: float) -> float:
    step = 0.0 if counts_per_rev is None else 2.0 * math.pi / counts_per_rev
    return max(math.sqrt(step * step / 12.0 + noise_rad * noise_rad), EXACT_FLOOR_RAD)


@dataclasses.dataclass(frozen=True)
class MeasurementModel:
    """Standard-deviation floors of each channel of a run.

    Attributes
    ----------
    link_floor_rad : float
        Link angles, rad.
    motor_floor_rad : float
        Rotor angles (of the rotor), rad.
    current_floor_a : float
        Currents as the sensor reads them, A.
    replay_current_a : float
        How closely a replay's currents follow the model, A (see the module docstring).
    """

    link_floor_rad: float
    motor_floor_rad: float
    current_floor_a: float = CURRENT_FLOOR_A
    replay_current_a: float = REPLAY_CURRENT_A

    @classmethod
    def from_sensors(cls, sensors: SensorSettings) -> MeasurementModel:
        """Return the floors the sensor settings imply (see the module docstring).

        Parameters
        ----------
        sensors : SensorSettings
            How the angles were measured.

        Returns
        -------
        MeasurementModel
        """
        return cls(link_floor_rad=_floor(sensors.link_counts_per_rev, sensors.link_noise_rad),
                   motor_floor_rad=_floor(sensors.motor_counts_per_rev,
                                          sensors.motor_noise_rad))

    def floors(self, with_current: bool) -> tuple[float, ...]:
        """Return the floors of the channels ``q1, q2, qm1, qm2[, i1, i2]``.

        A current's is the sensor's and the replay's errors together,
        ``hypot(current_floor_a, replay_current_a)``.
        """
        out = (self.link_floor_rad,) * 2 + (self.motor_floor_rad,) * 2
        current = math.hypot(self.current_floor_a, self.replay_current_a)
        return out + ((current,) * 2 if with_current else ())
