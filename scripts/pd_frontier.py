"""The tracking PD's trade between accuracy and voltage variation through real sensors.

    python scripts/pd_frontier.py

A grid over the PD's four gains (with flatness feed-forward, on the tracking
scenario, on the twin): for each point the MRSE and max |e| after 0.5 s with ideal
sensors, and the larger motor's total variation and the MRSE through the realistic
sensors. It prints how many points meet the deployable tracking targets at once
(MRSE <= 2e-3 rad, max |e| after 0.5 s <= 5e-3 rad, <= 400 V through the sensors)
and the most accurate points within the 400 V budget: the frontier the swarm's
pick sits on (docs/deployable-control.md).
"""

from __future__ import annotations

import itertools

import numpy as np

from flexjoint_mj.acceptance import SENSOR_TARGETS, SETTLE_S, TRACKING_TARGETS
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.twin import ControllerBatch, simulate_batch

GRID = {  # V/rad and V·s/rad: around the shipped tunings' gains, a decade of kp1 and kd2
    "kp1": (30.0, 45.0, 60.0, 70.0, 80.0, 100.0, 130.0, 170.0, 220.0, 300.0),
    "kd1": (3.0, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 10.0),
    "kp2": (40.0, 65.0, 100.0, 150.0, 220.0),
    "kd2": (0.5, 0.9, 1.5, 3.0, 5.0),
}


def main() -> None:
    scenario = get_scenario("tracking")
    gains = np.array(list(itertools.product(*GRID.values())))
    batch = ControllerBatch("pd", gains, feedforward="flatness")
    ideal = simulate_batch(batch, scenario, params=PAPER_PLANT, feedforward_model=PAPER_PLANT,
                           record=True)
    sensed = simulate_batch(batch, scenario, params=PAPER_PLANT, feedforward_model=PAPER_PLANT,
                            sensors=REALISTIC)
    after = ideal.trajectory(0).time_s >= SETTLE_S
    peak = np.array([np.max(np.abs(ideal.trajectory(i).error[after]))
                     for i in range(len(gains))])
    mrse = np.asarray(ideal.mrse)
    variation = np.max(np.asarray(sensed.total_variation), axis=1)
    within = variation <= SENSOR_TARGETS["total_variation_v_per_motor"]
    meets = (within & (mrse <= TRACKING_TARGETS["mrse_rad"])
             & (peak <= TRACKING_TARGETS["max_error_after_settle_rad"]))
    print(f"{len(gains)} PD gain sets on tracking (twin, flatness feed-forward): "
          f"{int(np.count_nonzero(meets))} meet MRSE <= 2e-3 rad, max |e| after 0.5 s "
          f"<= 5e-3 rad and <= 400 V through the realistic sensors at once; "
          f"{int(np.count_nonzero(within))} stay within 400 V")
    print(f"most accurate within 400 V: MRSE {np.min(mrse[within]):.3g} rad; "
          f"most accurate of all: {np.min(mrse):.3g} rad at "
          f"{variation[np.argmin(mrse)]:.0f} V")
    print("  kp1    kd1    kp2    kd2   MRSE (rad)  max|e|>0.5 s  V through sensors  "
          "MRSE through sensors")
    for i in np.flatnonzero(within)[np.argsort(mrse[within])][:10]:
        kp1, kd1, kp2, kd2 = gains[i]
        print(f"  {kp1:5.0f} {kd1:6.2f} {kp2:6.0f} {kd2:6.2f}   {mrse[i]:.3e}   "
              f"{peak[i]:.3e}     {variation[i]:6.0f}             {sensed.mrse[i]:.3e}")


if __name__ == "__main__":
    main()
