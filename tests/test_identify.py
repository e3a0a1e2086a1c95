"""Identification of the arm from recorded runs: recovery, intervals, refusals, files.

Recordings are made on the compiled twin (the reduced model the fit replays), so that
what separates the fit from the truth is the measurement alone: encoder rounding and,
where a test adds it, noise. Each test uses its own seeds.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint_mj.identification.design import DesignSettings, _scenario
from flexjoint_mj.identification.fit import NotIdentifiable, identify
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import Terms, terms_of
from flexjoint_mj.identification.rollout import (
    RecordedVoltage,
    recorded_scenario,
    rollout_batch,
)
from flexjoint_mj.identification.runs import RunData, check_run, read_run
from flexjoint_mj.params import PAPER_PLANT, read_plant_file
from flexjoint_mj.sensors import REALISTIC, SensorSettings, measure_run, noise_samples
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants


def _closed_loop_run(truth, seconds: float, sensors=REALISTIC) -> RunData:
    """The designed excitation under the shipped PD on the twin, recorded as a run."""
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    settings = DesignSettings(duration_s=seconds)
    scenario = _scenario(settings, 1.0)
    batch = ControllerBatch.from_controllers([shipped_controller("pd", "tracking")])
    result = simulate_batch(batch, scenario, params=truth, feedforward_model=PAPER_PLANT,
                            record=True, sensors=sensors)
    channels = result.trajectory(0).run_channels()
    return check_run("twin.npz", {"time_s": result.time_s, "voltage": result.voltage[0],
                                  **channels})


def _open_loop_run(truth, seconds: float, sensors: SensorSettings, name="open.npz",
                   with_current=False) -> RunData:
    """Multisine voltages on the twin from rest at a hanging pose, measured by sensors."""
    period = 1e-3
    t = np.arange(int(round(seconds / period)) + 1) * period
    voltage = np.stack([6.0 * np.sin(2.1 * t) + 3.0 * np.sin(13.0 * t) + 2.0 * np.sin(41 * t),
                        4.0 * np.sin(3.3 * t) + 2.0 * np.sin(17.0 * t)], axis=-1)
    q0 = np.array([-0.7, 0.1])
    scenario = recorded_scenario("truth", seconds, period, q0, q0 / np.array(truth.r))
    state = rollout_batch([truth], scenario, RecordedVoltage(t, voltage))[0]
    read = measure_run(sensors, state[:, 0:2], state[:, 2:4], period,
                       noise_samples(sensors, t.shape[0]))
    channels = {"time_s": t, "voltage": voltage, "q_measured": read["q"],
                "qm_measured": read["qm"]}
    if with_current:
        channels["current"] = state[:, 8:10]
    return check_run(name, channels)


def _truth(seed: int):
    return draw_plants(1, 0.15, seed, fields=ALL_BUT_GEOMETRY)[1][0]


def _datasheet(truth):
    """What a builder knows: the electrical constants from the motor's datasheet."""
    return PAPER_PLANT.replace(R=truth.R, L=truth.L, Km=truth.Km, Kb=truth.Kb)


def test_recovers_every_default_constant_from_a_closed_loop_recording():
    truth = _truth(seed=101)
    run = _closed_loop_run(truth, 4.0)
    terms = Terms(terms_of(("m", "I", "b", "c", "J", "B", "K")), _datasheet(truth))
    result = identify([run], terms, MeasurementModel.from_sensors(REALISTIC))
    error = result.estimates / terms.values(truth) - 1.0
    # The twin replays itself: only encoder rounding (4.8e-5 rad at the links) and the
    # first state within its counts separate the fit from the truth; measured errors are
    # below 2e-3, the 2 % target of a real recording is far wider.
    assert np.max(np.abs(error)) < 0.02, dict(zip(terms.labels, error, strict=True))
    # The replayed link angles match the readings to the encoder's resolution class:
    # the floor is 1.4e-5 rad, twice that allows for the stuck stretches' rounding.
    assert np.all(result.residual_rms[0, 0:2] < 3e-5)


def test_intervals_cover_the_truth_by_repetition():
    """Twelve noise realisations: the 95 % intervals must cover at least 9 of 12 times.

    With a true coverage of 95 % the chance of 8 or fewer is 0.3 %; each realisation is
    fixed by its seed, so the count is the same on every run of the test.
    """
    truth = PAPER_PLANT.replace(K=(560.0, 470.0), b=(1.1, 0.9))
    terms = Terms(terms_of(("K", "b")), PAPER_PLANT)
    hits = 0
    total = 0
    for seed in range(12):
        sensors = SensorSettings(name="noisy", link_counts_per_rev=2**17,
                                 motor_counts_per_rev=2**14, link_noise_rad=2e-4,
                                 motor_noise_rad=2e-3, noise_seed=seed)
        run = _open_loop_run(truth, 2.0, sensors)
        result = identify([run], terms, MeasurementModel.from_sensors(sensors))
        inside = (result.lower <= terms.values(truth)) & (terms.values(truth) <= result.upper)
        hits += int(np.sum(inside))
        total += inside.size
    assert hits >= 0.75 * total, f"{hits} of {total} intervals cover the truth"


def test_refuses_constants_the_runs_cannot_separate():
    truth = _truth(seed=7)
    run = _open_loop_run(truth, 2.0, REALISTIC)
    terms = Terms(terms_of(("B", "Kb")), _datasheet(truth))
    with pytest.raises(NotIdentifiable) as caught:
        identify([run], terms, MeasurementModel.from_sensors(REALISTIC))
    message = str(caught.value)
    assert "open.npz" in message and "no current channel" in message
    assert "\n" not in message


def test_currents_separate_rotor_damping_from_the_back_emf():
    truth = _truth(seed=8)
    run = _open_loop_run(truth, 2.0, REALISTIC, with_current=True)
    # Everything but B and Kb known: the fit starts from the paper's values of those two.
    terms = Terms(terms_of(("B", "Kb")), truth.replace(B=PAPER_PLANT.B, Kb=PAPER_PLANT.Kb))
    result = identify([run], terms, MeasurementModel.from_sensors(REALISTIC))
    # With the currents the voltage equation fixes Kb and the rotor's B apart; the
    # replay of the twin is exact up to the encoders, so 1 % is generous.
    assert np.allclose(result.estimates, terms.values(truth), rtol=1e-2)


def test_a_replay_s_currents_are_as_good_as_the_measurement_model_says():
    """The current floor's replay part against a tight reference of the same model."""
    from flexjoint_mj.identification.measurement import REPLAY_CURRENT_A
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    truth = _truth(seed=31)
    run = _closed_loop_run(truth, 3.0)
    scenario = recorded_scenario("replay", run.duration_s, run.period_s, run.q_measured[0],
                                 run.qm_measured[0], run.current[0])
    voltage = RecordedVoltage(run.time_s, run.voltage)
    replay = rollout_batch([truth], scenario, voltage)[0]
    # Fixed 20 us RK4 agrees with 5 us to 1e-9 A and 1e-12 rad: the reference.
    reference = np.asarray(simulate_batch(
        ControllerBatch("pd", np.zeros((1, 4))), scenario, disturbance=voltage, params=[truth],
        record=True, integrator="rk4", timestep_s=2e-5).state)[0]
    error = np.sqrt(np.mean((replay - reference) ** 2, axis=0))
    floors = MeasurementModel.from_sensors(REALISTIC)
    # Measured 4.9 and 2.9 mA here, 2.7-7.1 mA on the 30 s recovery runs: the constant
    # is the order of the replay's error, not a margin on it.
    ratio = error[8:10] / REPLAY_CURRENT_A
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # The angles meanwhile stay far inside their encoders' floors (measured 1.8-2.7e-7 and
    # 1.5e-5 rad), which is why they, not the currents, are compared.
    assert np.all(error[0:2] < floors.link_floor_rad / 10)
    assert np.all(error[2:4] < floors.motor_floor_rad / 2)


def test_currents_are_compared_only_for_an_armature_constant():
    from flexjoint_mj.identification.fit import OutputError

    truth = _truth(seed=32)
    run = _open_loop_run(truth, 2.0, REALISTIC, with_current=True)
    model = MeasurementModel.from_sensors(REALISTIC)
    mechanical = OutputError([run], Terms(terms_of(("K", "b")), truth), model)
    assert mechanical.channels == ("q_measured1", "q_measured2", "qm_measured1",
                                   "qm_measured2")
    # The recorded currents still give the first state: the rollout starts from them.
    start = mechanical._first_states(0, [truth], mechanical.start(truth)[None])[0]
    assert np.array_equal(start[8:10], run.current[0])
    electrical = OutputError([run], Terms(terms_of(("B", "Kb")), truth), model)
    assert electrical.channels[4:] == ("current1", "current2")
    # The sensor's resolution and the replay's error together (1 and 4 mA).
    assert electrical.floors[4] == pytest.approx(np.hypot(1e-3, 4e-3), rel=1e-12)


# --- Command line -------------------------------------------------------------------

def _save(path, run: RunData, drop=(), **replace):
    channels = {"time_s": run.time_s, "voltage": run.voltage, "q_measured": run.q_measured,
                "qm_measured": run.qm_measured}
    if run.current is not None:
        channels["current"] = run.current
    channels.update(replace)
    for name in drop:
        channels.pop(name)
    np.savez(path, **channels)
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    truth = _truth(seed=21)
    run = _open_loop_run(truth, 2.5, REALISTIC)
    # The fit of the command-line tests moves K and b; every other constant is known.
    plant_file = folder / "known.json"
    plant_file.write_text(json.dumps(truth.replace(K=PAPER_PLANT.K, b=PAPER_PLANT.b).to_dict()))
    return {"folder": folder, "run": run, "truth": truth, "datasheet": plant_file,
            "path": _save(folder / "good.npz", run)}


def _bad_runs(run: RunData, folder):
    t = run.time_s.copy()
    jittered = t.copy()
    jittered[100] += 2e-4
    nan = run.q_measured.copy()
    nan[50, 1] = np.nan
    saturated = run.voltage.copy()
    saturated[200:600, 0] = 40.0
    coarse = {k: v[::4] for k, v in {"time_s": t, "voltage": run.voltage,
                                     "q_measured": run.q_measured,
                                     "qm_measured": run.qm_measured}.items()}
    short = {k: v[:1000] for k, v in {"time_s": t, "voltage": run.voltage,
                                      "q_measured": run.q_measured,
                                      "qm_measured": run.qm_measured}.items()}
    over = run.voltage.copy()
    over[300, 1] = 41.0
    backwards = t.copy()
    backwards[1:] = t[0] - (t[1:] - t[0])
    current = np.zeros_like(run.voltage)
    current[10, 0] = np.inf
    cases = {
        "missing": (_save(folder / "missing.npz", run, drop=("qm_measured",)), "qm_measured"),
        "non-uniform": (_save(folder / "jitter.npz", run, time_s=jittered), "time_s"),
        "nan": (_save(folder / "nan.npz", run, q_measured=nan), "q_measured"),
        "saturated": (_save(folder / "saturated.npz", run, voltage=saturated), "voltage"),
        "over-limit": (_save(folder / "over.npz", run, voltage=over), "voltage"),
        "backwards": (_save(folder / "backwards.npz", run, time_s=backwards), "time_s"),
        "length": (_save(folder / "length.npz", run, qm_measured=run.qm_measured[:-5]),
                   "qm_measured"),
        "shape": (_save(folder / "shape.npz", run, voltage=run.voltage[:, 0]), "voltage"),
        "current": (_save(folder / "current.npz", run, current=current), "current"),
    }
    np.savez(folder / "coarse.npz", **coarse)
    np.savez(folder / "short.npz", **short)
    cases["coarse"] = (folder / "coarse.npz", "time_s")
    cases["short"] = (folder / "short.npz", "time_s")
    # A CSV with one of a pair's columns missing.
    header = "time_s,voltage1,voltage2,q_measured1,q_measured2,qm_measured1"
    rows = np.column_stack([t, run.voltage, run.q_measured, run.qm_measured[:, 0]])
    np.savetxt(folder / "column.csv", rows, delimiter=",", header=header, comments="")
    cases["csv-column"] = (folder / "column.csv", "qm_measured")
    return cases


_BAD_RUNS = ["missing", "non-uniform", "nan", "saturated", "coarse", "short", "over-limit",
             "backwards", "length", "shape", "current", "csv-column"]


@pytest.mark.parametrize("case", _BAD_RUNS)
def test_bad_runs_exit_2_in_one_line_naming_run_and_channel(recorded, case, tmp_path,
                                                             capsys):
    from flexjoint_mj.identify import main

    path, channel = _bad_runs(recorded["run"], tmp_path)[case]
    out = tmp_path / "plant.json"
    status = main([str(path), "--out", str(out), "--json", str(tmp_path / "r.json"),
                   "--report", str(tmp_path / "report")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and path.name in err and f"channel {channel}" in err
    assert not out.exists() and not (tmp_path / "r.json").exists()
    assert not (tmp_path / "report").exists()


def test_a_bad_held_out_run_exits_2_naming_it_before_the_fit(recorded, tmp_path, capsys):
    from flexjoint_mj.identify import main

    path, channel = _bad_runs(recorded["run"], tmp_path)["nan"]
    out = tmp_path / "plant.json"
    status = main([str(recorded["path"]), "--out", str(out), "--fit", "K,b",
                   "--plant-params", str(recorded["datasheet"]), "--validate", str(path)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert f"run {path.name}: channel {channel}" in err and not out.exists()


def test_a_fit_the_runs_cannot_support_exits_2_without_outputs(recorded, tmp_path, capsys):
    from flexjoint_mj.identify import main

    out = tmp_path / "plant.json"
    status = main([str(recorded["path"]), "--out", str(out), "--fit", "B,Kb",
                   "--plant-params", str(recorded["datasheet"]), "--sensors", "realistic"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "cannot identify" in err
    assert "good.npz" in err and "qm_measured" in err
    assert not out.exists()


def test_round_trip_identify_write_read_simulate(recorded, tmp_path, capsys):
    from flexjoint_mj import simulate
    from flexjoint_mj.identify import main

    out, summary = tmp_path / "arm.json", tmp_path / "summary.json"
    status = main([str(recorded["path"]), "--out", str(out), "--fit", "K,b",
                   "--plant-params", str(recorded["datasheet"]), "--sensors", "realistic",
                   "--json", str(summary)])
    assert status == 0, capsys.readouterr().err
    identified = read_plant_file(out)
    record = json.loads(summary.read_text())
    assert record["fitted"] == ["K", "b"]
    assert set(record) >= {"fitted", "estimates", "intervals", "wall_seconds"}
    # The file holds the estimates exactly as the JSON reports them.
    assert list(identified.K) == record["estimates"]["K"]
    for (low, high), value in zip(record["intervals"]["K"], recorded["truth"].K, strict=True):
        assert low < high
        # Only rounding separates the twin's replay from the truth: within 0.5 %.
        assert abs(value / (0.5 * (low + high)) - 1.0) < 5e-3
    # Every other constant is the plant file's.
    assert identified.R == recorded["truth"].R and identified.m == recorded["truth"].m
    status = simulate.main(["--scenario", "setpoint", "--controller", "pd", "--plant",
                            "analytic", "--duration", "0.2", "--plant-params", str(out),
                            "--json", str(tmp_path / "sim.json")])
    assert status == 0, capsys.readouterr().err
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert sim["meta"]["plant_params"]["K"] == list(identified.K)


def test_run_files_from_simulate_save_read_back(tmp_path, capsys):
    from flexjoint_mj import simulate

    for suffix in (".npz", ".csv"):
        path = tmp_path / f"run{suffix}"
        status = simulate.main(["--scenario", "setpoint", "--controller", "pd", "--duration",
                                "2.0", "--sensors", "realistic", "--save", str(path)])
        assert status == 0, capsys.readouterr().err
        run = read_run(path)
        assert run.samples == 2001 and run.current is not None
    npz, csv = read_run(tmp_path / "run.npz"), read_run(tmp_path / "run.csv")
    # The CSV holds 17 significant digits: the same numbers.
    for name in ("time_s", "voltage", "q_measured", "qm_measured", "current"):
        assert np.array_equal(getattr(npz, name), getattr(csv, name)), name
    from flexjoint_mj.trajectory import load

    trajectory = load(tmp_path / "run.npz")
    # The measured angles are the sensors' (quantised), not the plant's.
    assert np.array_equal(npz.q_measured, trajectory.sensed[:, 0:2])
    assert not np.array_equal(npz.q_measured, trajectory.state[:, 0:2])


def test_design_writes_a_scenario_file_every_command_runs(tmp_path, capsys):
    from flexjoint_mj import simulate
    from flexjoint_mj.identify import main
    from flexjoint_mj.scenario_files import read_scenario_file

    design = tmp_path / "excite.json"
    assert main(["--design", str(design), "--duration", "4"]) == 0
    printed = capsys.readouterr().out
    assert "condition number" in printed and "K[joint 2]" in printed
    scenario = read_scenario_file(design)
    assert scenario.duration_s == 4.0 and scenario.tuned_for == "tracking"
    meta = scenario.meta
    assert max(meta["peak_voltage_v"]) <= 0.8 * PAPER_PLANT.voltage_limit
    low, high = np.array(meta["angle_range_rad"])
    assert np.all(np.array(meta["q_range_rad"][0]) >= low)
    assert np.all(np.array(meta["q_range_rad"][1]) <= high)
    status = simulate.main(["--scenario", str(design), "--controller", "pd", "--duration", "1",
                            "--json", str(tmp_path / "run.json")])
    assert status == 0, capsys.readouterr().err
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["scenario"] == "excitation"


@pytest.mark.parametrize("flag", ["--json", "--plot"])
def test_simulate_refuses_to_write_over_its_scenario_file(flag, tmp_path, capsys):
    from flexjoint_mj import simulate
    from flexjoint_mj.scenario_files import write_scenario_file

    path = write_scenario_file(_scenario(DesignSettings(duration_s=2.0), 1.0),
                               tmp_path / ("excite.json" if flag == "--json" else "x.png"))
    before = path.read_bytes()
    # A scenario file is named by its .json suffix; the plot's must be .png, so the
    # --plot case reads the file through a name that only the collision check refuses.
    scenario = path if flag == "--json" else tmp_path / "link.json"
    if flag == "--plot":
        scenario.symlink_to(path)
    status = simulate.main(["--scenario", str(scenario), "--controller", "pd", "--plant",
                            "analytic", "--duration", "0.1", flag, str(path)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1
    assert "is --scenario, which this command reads" in err
    assert path.read_bytes() == before


def test_design_refuses_to_write_its_experiment_over_the_one_it_assesses(tmp_path, capsys):
    from flexjoint_mj.identify import main
    from flexjoint_mj.scenario_files import write_scenario_file

    path = write_scenario_file(_scenario(DesignSettings(duration_s=2.0), 1.0),
                               tmp_path / "excite.json")
    before = path.read_bytes()
    status = main(["--design", str(path), "--scenario", str(path)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "is --scenario" in err
    assert path.read_bytes() == before


def test_open_loop_scenario_file_drives_the_motors(tmp_path):
    from flexjoint_mj.closed_loop import run as closed_loop_run
    from flexjoint_mj.plant import AnalyticPlant
    from flexjoint_mj.scenario_files import read_scenario_file

    path = tmp_path / "open.json"
    rows = [[5.0, -3.0]] * 100 + [[-2.0, 1.0]] * 101
    path.write_text(json.dumps({"name": "open", "duration_s": 0.2, "q0": [-0.5, 0.0],
                                "start": "holding", "voltage": {"type": "samples",
                                                                "values_v": rows}}))
    scenario = read_scenario_file(path)
    from flexjoint_mj.baselines import PDController, PDGains

    zero = PDController(joints=(PDGains(0.0, 0.0), PDGains(0.0, 0.0)))
    trajectory = closed_loop_run(AnalyticPlant(), zero, scenario,
                                 disturbance=scenario.input_voltage)
    # The loop applies the file's voltages held per period, exactly (a zero-gain PD adds 0).
    assert np.array_equal(trajectory.voltage[:-1], np.array(rows[:200]))


def test_scenario_file_round_trip(tmp_path):
    from flexjoint_mj.scenario_files import read_scenario_file, write_scenario_file

    scenario = _scenario(DesignSettings(duration_s=3.0), 0.5)
    path = write_scenario_file(scenario, tmp_path / "s.json")
    back = read_scenario_file(path)
    t = np.linspace(0.0, 3.0, 301)
    # JSON keeps every float exactly (repr round trip), so the paths agree bit for bit.
    for a, b in zip(scenario.reference(t), back.reference(t), strict=True):
        assert np.array_equal(a, b)
    assert back.start == "holding" and back.q0 == scenario.q0


def test_bad_scenario_file_exits_2(tmp_path, capsys):
    from flexjoint_mj import simulate

    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"reference": {"joint1": {"type": "spiral", "parameters": {}},
                                              "joint2": {"type": "constant",
                                                         "parameters": {"value": 0}}}}))
    status = simulate.main(["--scenario", str(path), "--json", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "spiral" in err
    assert not (tmp_path / "r.json").exists()


def test_unknown_fit_name_exits_2(recorded, tmp_path, capsys):
    from flexjoint_mj.identify import main

    status = main([str(recorded["path"]), "--out", str(tmp_path / "p.json"), "--fit", "lc"])
    assert status == 2 and "geometry" in capsys.readouterr().err
