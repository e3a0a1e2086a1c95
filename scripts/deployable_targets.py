"""Print every figure of the shipped deployable tunings beside its target (and --json FILE).

    python scripts/deployable_targets.py [--json FILE] [--draws 200]

Tracking (t1, it2, pd): the figures of :func:`flexjoint_mj.acceptance.tracking_figures`
(MuJoCo compiled loop, 0.1 ms RK4 per step, holding start, twin and nudges, plant
draws, unseen references, realistic sensors); sine: MRSE and the last second's mean
|e|; set point: reversals after settling and the MRSE against the paper procedure's
shipped tuning of the same kind, all on MuJoCo.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from flexjoint_mj.acceptance import (
    SENSOR_TARGETS,
    TRACKING_TARGETS,
    setpoint_figures,
    sine_figures,
    tracking_figures,
)
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.sensors import REALISTIC

KINDS = ("t1", "it2", "pd")


def _row(name: str, value, target, ok: bool) -> str:
    return f"  {name:<44} {value!s:<34} {target!s:<12} {'ok' if ok else 'MISSED'}"


def _short(value):
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return str(value)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=pathlib.Path, default=None)
    parser.add_argument("--draws", type=int, default=200)
    args = parser.parse_args()
    report = {}
    limit = TRACKING_TARGETS
    for kind in KINDS:
        tracking = tracking_figures(shipped_controller(kind, "tracking"), draws=args.draws,
                                    sensors=REALISTIC)
        sine = sine_figures(shipped_controller(kind, "sine"))
        setpoint = setpoint_figures(shipped_controller(kind, "setpoint"))
        paper = setpoint_figures(shipped_controller(kind, tuning="paper"))
        report[kind] = {"tracking": tracking, "sine": sine, "setpoint": setpoint,
                        "paper_setpoint": paper}
        m, sensed = tracking["mujoco"], tracking["through_sensors"]
        worst_unseen = max(r["mrse_rad"] for r in tracking["references"].values())
        rows = [
            ("tracking MRSE on MuJoCo (rad)", m["mrse_rad"], limit["mrse_rad"],
             m["mrse_rad"] <= limit["mrse_rad"]),
            ("  at 0.1 ms RK4 per step", tracking["fine_step"]["mrse_rad"], limit["mrse_rad"],
             tracking["fine_step"]["mrse_rad"] <= limit["mrse_rad"]),
            ("max |e| after 0.5 s (rad)", m["max_error_after_settle_rad"],
             limit["max_error_after_settle_rad"],
             m["max_error_after_settle_rad"] <= limit["max_error_after_settle_rad"]),
            ("  at 0.1 ms RK4 per step", tracking["fine_step"]["max_error_after_settle_rad"],
             limit["max_error_after_settle_rad"],
             tracking["fine_step"]["max_error_after_settle_rad"]
             <= limit["max_error_after_settle_rad"]),
            ("max |e| whole run, holding start (rad)", tracking["holding"]["max_error_rad"],
             limit["max_error_after_settle_rad"],
             tracking["holding"]["max_error_rad"] <= limit["max_error_after_settle_rad"]),
            ("reversals per motor (0.5 V band)", m["reversals_per_motor"],
             limit["reversals_per_motor"],
             max(m["reversals_per_motor"]) <= limit["reversals_per_motor"]),
            ("total variation per motor (V)", m["total_variation_v_per_motor"],
             limit["total_variation_v_per_motor"],
             max(m["total_variation_v_per_motor"]) <= limit["total_variation_v_per_motor"]),
            ("periods at the limit after 0.5 s", m["saturated_periods_after_settle"], 0,
             m["saturated_periods_after_settle"] == 0),
            ("|MuJoCo / twin - 1|", tracking["mujoco_twin_gap"], limit["mujoco_twin_gap"],
             tracking["mujoco_twin_gap"] <= limit["mujoco_twin_gap"]),
            ("spread over physically identical nudges", tracking["nudge_spread"],
             limit["nudge_spread"], tracking["nudge_spread"] <= limit["nudge_spread"]),
        ]
        if args.draws:
            rows.append((f"median MRSE, {args.draws} draws ±20 % (rad)",
                         tracking["draws_median_mrse_rad"], limit["draws_median_mrse_rad"],
                         tracking["draws_median_mrse_rad"] <= limit["draws_median_mrse_rad"]))
        rows += [
            ("worst MRSE on unseen references (rad)", worst_unseen, limit["unseen_mrse_rad"],
             worst_unseen <= limit["unseen_mrse_rad"]),
            ("realistic sensors: MRSE (rad)", sensed["mrse_rad"], SENSOR_TARGETS["mrse_rad"],
             sensed["mrse_rad"] <= SENSOR_TARGETS["mrse_rad"]),
            ("realistic sensors: reversals per motor", sensed["reversals_per_motor"],
             SENSOR_TARGETS["reversals_per_motor"],
             max(sensed["reversals_per_motor"]) <= SENSOR_TARGETS["reversals_per_motor"]),
            ("realistic sensors: total variation (V)", sensed["total_variation_v_per_motor"],
             SENSOR_TARGETS["total_variation_v_per_motor"],
             max(sensed["total_variation_v_per_motor"])
             <= SENSOR_TARGETS["total_variation_v_per_motor"]),
            ("sine MRSE (rad)", sine["mrse_rad"], 0.05, sine["mrse_rad"] <= 0.05),
            ("sine mean |e| over the last second (rad)", sine["mean_error_last_s_rad"], 5e-4,
             sine["mean_error_last_s_rad"] <= 5e-4),
        ]
        after = setpoint["reversals_after_settling_per_motor"]
        rows.append(("set point: reversals after settling", after, 10,
                     after is not None and max(after) <= 10))
        ratio = setpoint["mrse_rad"] / paper["mrse_rad"] - 1.0
        rows.append(("set point MRSE against the paper procedure's", f"{100 * ratio:+.1f} %",
                     "<= +10 %", ratio <= 0.10))
        print(f"{kind}:")
        for name, value, target, ok in rows:
            print(_row(name, _short(value), target, ok))
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
