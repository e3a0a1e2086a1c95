"""The closed-loop runner with stand-in plants of known behaviour, and the trajectory record."""

import json
import math

import numpy as np
import pytest

from flexjoint_mj.closed_loop import DIVERGENCE_NORM, run
from flexjoint_mj.params import PlantParams
from flexjoint_mj.scenarios import get_scenario, with_duration
from flexjoint_mj.signals import Disturbance, pulse_train
from flexjoint_mj.trajectory import STATE_COLUMNS, Trajectory, atomic_write, load

PERIOD = 1e-3  # s, the scenarios' control period
LIMIT = 40.0  # V, section 7


class DoubleIntegratorPlant:
    """Two decoupled double integrators q'' = gain * u, stepped exactly (zero-order hold)."""

    def __init__(self, gain=2.0, control_period=PERIOD, limit=LIMIT):
        self.gain, self.control_period, self.limit = gain, control_period, limit
        self._x = np.zeros(10)
        self.time = 0.0

    def reset(self, x0=None):
        self._x = np.zeros(10) if x0 is None else np.array(x0, dtype=float)
        self.time = 0.0
        return self._x.copy()

    def step(self, u):
        a = self.gain * np.clip(u, -self.limit, self.limit)
        T = self.control_period
        x = self._x.copy()
        x[0:2] = x[0:2] + T * x[4:6] + 0.5 * T * T * a
        x[4:6] = x[4:6] + T * a
        self._x = x
        self.time += T
        return x.copy()

    @property
    def state(self):
        return self._x.copy()


class PD:
    """u = kp (q_ref - q) + kd (dq_ref - dq), limited to ±40 V."""

    def __init__(self, kp=5.0, kd=2.0):
        self.kp, self.kd = kp, kd

    def __call__(self, q_ref, dq_ref, q, dq):
        return np.clip(self.kp * (q_ref - q) + self.kd * (dq_ref - dq), -LIMIT, LIMIT)


@pytest.mark.parametrize("kp, kd", [(5.0, 2.0), (20.0, 1.0), (1.0, 4.0)])
def test_setpoint_run_matches_the_closed_form_linear_response(kp, kd):
    # Undelayed PD on q'' = b u is the linear recursion d_{k+1} = M d_k for the
    # deviation d = (q - 1, dq) from the set point; its solution is V Λ^k V⁻¹ d_0.
    gain, T = 2.0, PERIOD
    scenario = with_duration(get_scenario("setpoint"), 3.0)
    trajectory = run(DoubleIntegratorPlant(gain), PD(kp, kd), scenario)
    M = np.array([[1 - 0.5 * T * T * gain * kp, T - 0.5 * T * T * gain * kd],
                  [-T * gain * kp, 1 - T * gain * kd]])
    eigenvalues, vectors = np.linalg.eig(M)
    k = np.arange(scenario.n_steps + 1)
    coefficients = np.linalg.solve(vectors, np.array([-1.0, 0.0]))  # d_0: q = 0, ref 1
    deviation = np.real((vectors[None, :, :] * (eigenvalues[None, :] ** k[:, None])[:, None, :])
                        @ coefficients)
    # The two computations round differently over 3000 steps of a contracting map;
    # 1e-12 rad is about 1e4 ulp of the 1 rad step.
    for joint in range(2):
        np.testing.assert_allclose(trajectory.q[:, joint], 1.0 + deviation[:, 0],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(trajectory.dq[:, joint], deviation[:, 1], rtol=0, atol=1e-12)
    assert not trajectory.diverged
    assert trajectory.meta["stop_reason"] is None


@pytest.mark.parametrize("delay_s", [0.005, 0.05])
def test_delayed_tracking_run_matches_a_direct_recursion(delay_s):
    # A second implementation of the delayed loop: a plain recursion over a history list.
    gain, kp, kd, T = 2.0, 5.0, 2.0, PERIOD
    scenario = with_duration(get_scenario("sine"), 2.0)
    n = round(delay_s / T)
    trajectory = run(DoubleIntegratorPlant(gain), PD(kp, kd), scenario, delay_s=delay_s)
    t = np.arange(scenario.n_steps + 1) * T
    q, dq = [np.array([1.0, 1.0])], [np.zeros(2)]
    for k in range(scenario.n_steps):
        j = max(k - n, 0)
        u = np.clip(kp * (np.sin(t[k]) - q[j]) + kd * (np.cos(t[k]) - dq[j]), -LIMIT, LIMIT)
        a = gain * u
        q.append(q[k] + T * dq[k] + 0.5 * T * T * a)
        dq.append(dq[k] + T * a)
    # Same operations in the same order as the stand-in plant: equal to rounding
    # differences of numpy's sine only (1e-13 rad over 2000 steps).
    np.testing.assert_allclose(trajectory.q, np.array(q), rtol=0, atol=1e-13)
    np.testing.assert_allclose(trajectory.dq, np.array(dq), rtol=0, atol=1e-13)


class ScriptedPlant:
    """A plant whose state at step k is fixed in advance; it records every voltage it gets."""

    def __init__(self, rows, control_period=PERIOD):
        rng = np.random.default_rng(5)
        self.script = rng.normal(size=(rows, 10))
        self.control_period = control_period
        self.received = []
        self._k = 0

    def reset(self, x0=None):
        self.initial = np.array(x0)
        self.script[0] = x0
        self._k = 0
        return self.script[0].copy()

    def step(self, u):
        self.received.append(np.array(u, dtype=float))
        self._k += 1
        return self.script[self._k].copy()


class RecordingController:
    """Returns a fixed voltage pattern and remembers what it was given."""

    def __init__(self, voltage=(39.0, -20.0)):
        self.voltage = np.array(voltage)
        self.calls = []
        self.scaled_calls = 0

    def __call__(self, q_ref, dq_ref, q, dq):
        self.calls.append(np.concatenate([q_ref, dq_ref, q, dq]))
        return self.voltage.copy()

    def scaled_inputs(self, q_ref, dq_ref, q, dq):
        self.scaled_calls += 1
        return np.stack([0.5 * (q_ref - q), 0.1 * (dq_ref - dq)], axis=-1)


@pytest.mark.parametrize("delay_s", [0.0, 0.001, 0.2])
@pytest.mark.parametrize("amplitude", [0.0, 4.0])
def test_timing_delay_and_disturbance_placement(delay_s, amplitude):
    scenario = with_duration(get_scenario("tracking"), 1.5)
    rows = scenario.n_steps + 1
    plant, controller = ScriptedPlant(rows), RecordingController()
    disturbance = Disturbance(amplitude) if amplitude else None
    trajectory = run(plant, controller, scenario, disturbance=disturbance, delay_s=delay_s)
    n = round(delay_s / PERIOD)
    t = np.arange(rows) * PERIOD
    q_ref, dq_ref, _ = scenario.reference(t)
    script = plant.script
    seen = np.array(controller.calls)
    assert seen.shape == (rows - 1, 8)
    delayed_rows = np.maximum(np.arange(rows) - n, 0)
    # Exact equalities throughout: the runner only copies and adds these numbers.
    np.testing.assert_array_equal(seen[:, 0:2], q_ref[:-1])  # reference at t_k, not delayed
    np.testing.assert_array_equal(seen[:, 2:4], dq_ref[:-1])
    np.testing.assert_array_equal(seen[:, 4:6], script[delayed_rows[:-1], 0:2])  # q of t_{k-n}
    np.testing.assert_array_equal(seen[:, 6:8], script[delayed_rows[:-1], 4:6])
    np.testing.assert_array_equal(trajectory.measured, script[delayed_rows][:, [0, 1, 4, 5]])
    np.testing.assert_array_equal(trajectory.state, script)
    d = amplitude * np.stack([pulse_train(t, 1.0)] * 2, axis=-1)
    np.testing.assert_array_equal(np.array(plant.received), controller.voltage + d[:-1])
    np.testing.assert_array_equal(trajectory.controller_voltage,
                                  np.broadcast_to(controller.voltage, (rows, 2)))
    applied = np.clip(controller.voltage + d, -LIMIT, LIMIT)
    applied[-1] = applied[-2]  # the last row repeats the last held period
    np.testing.assert_array_equal(trajectory.voltage, applied)
    if amplitude:
        assert trajectory.voltage[800, 0] == 40.0  # 39 V + 4 V pulse, limited by the plant
        assert trajectory.voltage[800, 1] == -16.0
    np.testing.assert_array_equal(trajectory.time_s, t)
    assert trajectory.meta["delay_steps"] == n
    # Fuzzy inputs: computed once, after the run, from what the controller saw.
    assert controller.scaled_calls == 1
    expected_inputs = np.stack([0.5 * (q_ref - trajectory.measured[:, 0:2]),
                                0.1 * (dq_ref - trajectory.measured[:, 2:4])], axis=-1)
    np.testing.assert_array_equal(trajectory.fuzzy_inputs, expected_inputs)


class UnstablePlant(DoubleIntegratorPlant):
    """Positive feedback on q: q_{k+1} = 2 q_k, so the state doubles every step."""

    def step(self, u):
        self._x = 2.0 * self._x
        return self._x.copy()


class NanPlant(DoubleIntegratorPlant):
    """Returns a NaN state from step ``bad_step`` on."""

    def __init__(self, bad_step):
        super().__init__()
        self.bad_step, self.steps = bad_step, 0

    def step(self, u):
        self.steps += 1
        x = super().step(u)
        return np.full(10, np.nan) if self.steps >= self.bad_step else x


def test_a_diverging_state_stops_the_run_with_a_flag_and_nan_rows():
    scenario = with_duration(get_scenario("sine"), 1.0)  # starts at q = 1, qm = 50
    trajectory = run(UnstablePlant(), PD(), scenario)
    assert trajectory.diverged
    # |x0| = sqrt(2 + 2 * 50²) ≈ 70.7; doubling passes 1e6 after 14 steps.
    last_good = math.ceil(math.log2(DIVERGENCE_NORM / np.linalg.norm(trajectory.state[0]))) - 1
    assert np.all(np.isfinite(trajectory.state[: last_good + 1]))
    assert np.all(np.isnan(trajectory.state[last_good + 1:]))
    assert np.all(np.isnan(trajectory.voltage[last_good + 1:]))
    assert trajectory.state.shape == (1001, 10)
    assert "diverged" in trajectory.meta["stop_reason"]
    assert trajectory.meta["stop_time_s"] == pytest.approx((last_good + 1) * PERIOD, abs=1e-15)


def test_a_nan_state_stops_the_run():
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    trajectory = run(NanPlant(bad_step=37), PD(), scenario)
    assert trajectory.diverged
    assert np.all(np.isfinite(trajectory.state[:37])) and np.all(np.isnan(trajectory.state[37:]))


class NanController(PD):
    def __init__(self, bad_step):
        super().__init__()
        self.bad_step, self.calls = bad_step, 0

    def __call__(self, q_ref, dq_ref, q, dq):
        self.calls += 1
        return np.array([np.nan, 0.0]) if self.calls > self.bad_step else super().__call__(
            q_ref, dq_ref, q, dq)


def test_a_non_finite_voltage_never_reaches_the_plant():
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    plant = ScriptedPlant(scenario.n_steps + 1)
    trajectory = run(plant, NanController(bad_step=20), scenario)
    assert trajectory.diverged
    assert len(plant.received) == 20  # steps 0..19 only; the NaN of step 20 was held back
    assert "controller" in trajectory.meta["stop_reason"]
    assert np.all(np.isnan(trajectory.state[21:]))


def test_the_plant_params_set_the_initial_state_and_the_recorded_limit():
    plant = DoubleIntegratorPlant(limit=10.0)
    plant.params = PlantParams(r=(0.05, 0.1), voltage_limit=10.0)
    scenario = with_duration(get_scenario("sine"), 0.5)
    trajectory = run(plant, RecordingController((39.0, -39.0)), scenario)
    # 1e-15: q0 / r rounded once.
    np.testing.assert_allclose(trajectory.state[0, 2:4], [20.0, 10.0], rtol=1e-15)
    np.testing.assert_array_equal(trajectory.voltage[:, 0], 10.0)
    np.testing.assert_array_equal(trajectory.voltage[:, 1], -10.0)
    np.testing.assert_array_equal(trajectory.controller_voltage[:, 0], 39.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"delay_s": 0.0005}, "whole number"), ({"delay_s": 1.0}, "shorter than the run"),
     ({"delay_s": -0.1}, "delay_s")],
)
def test_bad_run_settings_are_refused(kwargs, message):
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    with pytest.raises(ValueError, match=message):
        run(DoubleIntegratorPlant(), PD(), scenario, **kwargs)


def test_control_periods_must_agree():
    with pytest.raises(ValueError, match="control_period"):
        run(DoubleIntegratorPlant(control_period=5e-4), PD(), get_scenario("setpoint"))


def _small_trajectory(with_inputs=True):
    scenario = with_duration(get_scenario("tracking"), 0.3)
    controller = RecordingController() if with_inputs else PD()
    return run(DoubleIntegratorPlant(), controller, scenario,
               disturbance=Disturbance(2.0, delay_s=0.1), delay_s=0.01)


@pytest.mark.parametrize("with_inputs", [True, False])
def test_npz_round_trip_is_exact(tmp_path, with_inputs):
    trajectory = _small_trajectory(with_inputs)
    path = trajectory.save(tmp_path / "run.npz")
    loaded = load(path)
    for name in ("time_s", "q_ref", "dq_ref", "state", "measured", "voltage",
                 "controller_voltage"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(trajectory, name))
    if with_inputs:
        np.testing.assert_array_equal(loaded.fuzzy_inputs, trajectory.fuzzy_inputs)
    else:
        assert loaded.fuzzy_inputs is None
    assert loaded.meta == trajectory.meta
    assert loaded.scenario == "tracking" and loaded.diverged is False
    assert Trajectory.load(path).meta == trajectory.meta


def test_csv_holds_every_column_to_full_precision(tmp_path):
    trajectory = _small_trajectory()
    path = trajectory.save(tmp_path / "run.csv")
    with open(path, encoding="utf-8") as handle:
        header_line = handle.readline()
        names = handle.readline().strip().split(",")
    assert json.loads(header_line[2:])["scenario"] == "tracking"
    assert names[:5] == ["time_s", "q_ref1", "q_ref2", "dq_ref1", "dq_ref2"]
    assert names[5:15] == list(STATE_COLUMNS)
    table = np.loadtxt(path, delimiter=",", skiprows=2)
    assert table.shape == (trajectory.n_steps + 1, len(names))
    # Exact: %.17g round-trips every double.
    np.testing.assert_array_equal(table[:, 5:15], trajectory.state)
    np.testing.assert_array_equal(table[:, names.index("voltage1")], trajectory.voltage[:, 0])
    inputs = [names.index(f"x{i}_joint{j}") for j in (1, 2) for i in (1, 2)]
    np.testing.assert_array_equal(table[:, inputs], trajectory.fuzzy_inputs.reshape(-1, 4))
    # The run's channels (what an identification reads) close the table.
    assert names[-6:] == ["q_measured1", "q_measured2", "qm_measured1", "qm_measured2",
                          "current1", "current2"]
    np.testing.assert_array_equal(table[:, -2:], trajectory.state[:, 8:10])


def test_a_failed_save_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    trajectory = _small_trajectory()
    path = tmp_path / "run.npz"
    path.write_bytes(b"previous contents")

    def broken_savez(*args, **kwargs):
        raise KeyboardInterrupt  # as if the user pressed Ctrl-C mid-write

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(KeyboardInterrupt):
        trajectory.save(path)
    assert path.read_bytes() == b"previous contents"
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]


def test_atomic_write_refuses_a_missing_directory(tmp_path):
    with pytest.raises(ValueError, match="does not exist"), \
            atomic_write(tmp_path / "nowhere" / "file.txt", "w"):
        pass


@pytest.mark.parametrize("name", ["run.json", "run"])
def test_unknown_suffix_is_refused(tmp_path, name):
    with pytest.raises(ValueError, match=r"\.npz or \.csv"):
        _small_trajectory().save(tmp_path / name)


def test_load_refuses_what_is_not_a_trajectory(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a trajectory"):
        load(tmp_path / "other.npz")
    with pytest.raises(ValueError, match=".npz"):
        load(tmp_path / "run.csv")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="cannot read"):
        load(tmp_path / "junk.npz")


def test_trajectory_checks_its_rows_and_is_read_only():
    trajectory = _small_trajectory()
    with pytest.raises(ValueError, match="rows"):
        Trajectory(time_s=trajectory.time_s, q_ref=trajectory.q_ref[:-1],
                   dq_ref=trajectory.dq_ref, state=trajectory.state,
                   measured=trajectory.measured, voltage=trajectory.voltage,
                   controller_voltage=trajectory.controller_voltage, fuzzy_inputs=None,
                   scenario="tracking")
    with pytest.raises(ValueError):
        trajectory.state[0, 0] = 1.0  # read-only array
    np.testing.assert_array_equal(trajectory.error, trajectory.q_ref - trajectory.state[:, 0:2])


def test_meta_names_the_plant_controller_and_settings():
    def hold(q_ref, dq_ref, q, dq):
        return np.zeros(2)

    scenario = with_duration(get_scenario("setpoint"), 0.2)
    trajectory = run(DoubleIntegratorPlant(), hold, scenario, disturbance=Disturbance(1.0),
                     delay_s=0.01)
    meta = trajectory.meta
    assert meta["plant"] == "DoubleIntegratorPlant"
    assert meta["controller"].endswith("hold")
    assert meta["disturbance"]["amplitude_v"] == 1.0 and meta["delay_steps"] == 10
    assert meta["samples"] == 201 and meta["stop_reason"] is None
    json.dumps(meta, allow_nan=False)  # JSON-ready
    meta_pd = run(DoubleIntegratorPlant(), PD(), scenario).meta
    assert meta_pd["controller"] == "PD" and meta_pd["disturbance"] is None
