"""The Gymnasium environment: registration, the env checker, seeding, the policy of any
controller against simulate (a second implementation of the same closed loop), the
vector environment against single ones, termination, and filming with RecordVideo."""

import pathlib
import subprocess
import sys
from importlib.metadata import entry_points

import numba
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import flexjoint_mj.gym as fg  # noqa: E402
from flexjoint_mj.closed_loop import scenario_feedforward  # noqa: E402
from flexjoint_mj.controllers import shipped_controller  # noqa: E402
from flexjoint_mj.scenarios import get_scenario, scenario_names, with_duration  # noqa: E402
from flexjoint_mj.sensors import SensorSettings, sensor_settings  # noqa: E402
from flexjoint_mj.signals import Disturbance  # noqa: E402
from flexjoint_mj.simulate import simulate  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
THREADS = numba.config.NUMBA_NUM_THREADS  # the parallel step (one thread on a 1-core machine)
PLUGIN = ROOT / "examples" / "plugin"
# Realistic encoders with angle noise on top: the noise stream depends on the seed.
NOISY = SensorSettings(name="noisy", link_counts_per_rev=2**17, motor_counts_per_rev=4 * 4096,
                       speed_cutoff_hz=100.0, link_noise_rad=1e-4, motor_noise_rad=1e-3)
# Same trajectory as simulate: on MuJoCo both run the same compiled advance on the same
# model (equal to the bit, observed); on the analytic plant simulate's per-step loop
# integrates in numpy and the env in the compiled twin, the same scheme rounded
# differently (observed 2e-14 rad over a 3 s run). 1e-12 rad is what the policy promises.
SAME_RUN_RAD = 1e-12


def _run_episode(env, policy, *, seed=0):
    """States (true, after each step, the reset's first) and the last info of one episode."""
    obs, info = env.reset(seed=seed)
    states = [info["state"]]
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        states.append(info["state"])
        if terminated or truncated:
            return np.array(states), info


def test_importing_the_package_does_not_import_gymnasium():
    code = ("import sys, flexjoint_mj, flexjoint_mj.simulation; "
            "sys.exit('gymnasium' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0


def test_every_scenario_has_an_id_and_the_entry_point_registers_them():
    ids = fg.env_ids()
    assert ids[fg.GENERIC_ID] is None
    assert sorted(v for v in ids.values() if v) == sorted(scenario_names())
    assert "flexjoint_mj/FlexJointTracking-v0" in ids
    (point,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "flexjoint_mj"]
    assert point.load() is fg.register_envs
    for env_id in ids:
        assert gym.spec(env_id).vector_entry_point.endswith("FlexJointVectorEnv")
    assert gym.spec(fg.GENERIC_ID).kwargs == {"scenario": "tracking"}
    env = gym.make("flexjoint_mj.gym:flexjoint_mj/FlexJoint-v0", plant="analytic",
                   duration_s=0.01)
    assert env.unwrapped.settings.scenario.name == "tracking"


@pytest.mark.parametrize("env_id", list(fg.env_ids()))
def test_env_checker_passes_for_every_id(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, plant="analytic", sensors=NOISY, plant_error=0.1, duration_s=0.05,
                   feedforward=True).unwrapped
    check_env(env, skip_render_check=True)


def test_env_checker_passes_on_mujoco_with_a_delay_and_a_disturbance():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(fg.GENERIC_ID, plant="mujoco", delay_s=0.003, disturbance=2.0,
                   duration_s=0.05).unwrapped
    check_env(env, skip_render_check=True)


def test_a_seed_fixes_plant_noise_and_trajectory_and_another_seed_changes_them():
    def episode(seed):
        env = gym.make(fg.GENERIC_ID, plant="analytic", sensors=NOISY, plant_error=0.2,
                       duration_s=0.03)
        actions = np.random.default_rng(1).uniform(-10.0, 10.0, (30, 2))
        obs, info = env.reset(seed=seed)
        rows, plant = [obs], env.unwrapped.plant_params
        for action in actions:
            obs, reward, *_ = env.step(action)
            rows.append(np.append(obs, reward))
        return np.concatenate(rows), plant, info["noise_seed"]

    first, again, other = episode(3), episode(3), episode(4)
    np.testing.assert_array_equal(first[0], again[0])  # exact: the same numbers drawn
    assert first[1] == again[1] and first[2] == again[2]
    assert first[1] != other[1] and first[2] != other[2]
    assert not np.array_equal(first[0], other[0])


def _plugin_controller():
    sys.path.insert(0, str(PLUGIN))
    try:
        import flexjoint_pid
    finally:
        sys.path.remove(str(PLUGIN))
    from flexjoint_mj.kinds import JointLawController

    return JointLawController(flexjoint_pid.KIND, [[60.0, 5.0, 3.0, 2.0], [40.0, 5.0, 2.0, 2.0]],
                              feedforward="flatness", integral_gain=(2.0, 1.0))


@pytest.mark.parametrize("kind, plant, sensors, disturbance_v, delay_s", [
    ("t1", "mujoco", "realistic", 2.0, 0.002),
    ("it2", "mujoco", "realistic", 0.0, 0.0),
    ("pd", "analytic", "ideal", 1.0, 0.0),
    ("plugin", "mujoco", "ideal", 0.0, 0.001),
])
def test_policy_of_any_kind_makes_the_trajectory_simulate_makes(kind, plant, sensors,
                                                                 disturbance_v, delay_s):
    duration_s = 1.5  # s: the first move of both joints, with the planned start
    controller = _plugin_controller() if kind == "plugin" else shipped_controller(kind,
                                                                                  "tracking")
    env = gym.make(fg.GENERIC_ID, plant=plant, sensors=sensors, disturbance=disturbance_v,
                   delay_s=delay_s, duration_s=duration_s)
    states, info = _run_episode(env, fg.as_policy(controller, env))
    scenario = with_duration(get_scenario("tracking"), duration_s)
    run = simulate(controller, scenario, plant=plant, sensors=sensor_settings(sensors),
                   disturbance=Disturbance(disturbance_v) if disturbance_v else None,
                   delay_s=delay_s)
    assert not run.trajectory.diverged
    assert np.max(np.abs(states[:, 0:4] - run.trajectory.state[:, 0:4])) <= SAME_RUN_RAD
    # The running MRSE is eq. (22) of the same samples (rounding of the sum's order).
    assert info["mrse"] == pytest.approx(run.metrics.mrse, rel=1e-9)


def test_noise_drawn_in_chunks_is_the_noise_simulate_draws(monkeypatch):
    """The env's noise buffer, refilled every few samples, reads the package's noise."""
    import flexjoint_mj.gym.engine as engine

    monkeypatch.setattr(engine, "NOISE_ROWS", 7)  # samples per refill: many refills
    duration_s = 0.3
    env = gym.make(fg.GENERIC_ID, plant="analytic", sensors=NOISY, duration_s=duration_s)
    controller = shipped_controller("pd", "tracking")
    states, info = _run_episode(env, fg.as_policy(controller, env), seed=8)
    run = simulate(controller, with_duration(get_scenario("tracking"), duration_s),
                   plant="analytic", sensors=NOISY.with_seed(info["noise_seed"]))
    # The per-step loop in numpy against the compiled twin (see SAME_RUN_RAD).
    assert np.max(np.abs(states[:, 0:4] - run.trajectory.state[:, 0:4])) <= SAME_RUN_RAD
    second, _ = _run_episode(env, fg.as_policy(controller, env), seed=8)
    np.testing.assert_array_equal(states, second)  # exact: the same seed, the same draws


def test_policy_restarts_at_time_zero_and_refuses_an_observation_out_of_order():
    env = gym.make(fg.GENERIC_ID, plant="analytic", duration_s=0.02)
    policy = fg.as_policy(shipped_controller("pd", "tracking"), env)
    first, _ = _run_episode(env, policy)
    second, _ = _run_episode(env, policy)  # the same episode again: state fully reset
    np.testing.assert_array_equal(first, second)
    obs, _ = env.reset()
    policy(obs)
    skipped = obs.copy()
    skipped[0] = 0.005  # s: sample 5 after sample 0
    with pytest.raises(ValueError, match="in order"):
        policy(skipped)


@pytest.mark.parametrize("plant, threads", [("analytic", 1), ("mujoco", 1),
                                            ("analytic", THREADS), ("mujoco", THREADS)])
def test_vector_env_equals_single_envs_with_the_same_seeds(plant, threads, monkeypatch):
    """Exact: each environment is one row of the same kernel, with its own generator."""
    import flexjoint_mj.gym.engine as engine

    monkeypatch.setattr(engine, "NOISE_ROWS", 7)  # noise refilled within and across episodes
    count, steps, duration_s = 3, 45, 0.02  # two autoresets within the run
    options = dict(plant=plant, sensors=NOISY, plant_error=0.1, duration_s=duration_s,
                   disturbance=1.0)
    vector = gym.make_vec(fg.GENERIC_ID, num_envs=count, vectorization_mode="vector_entry_point",
                          threads=threads, **options)
    assert vector.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    singles = [gym.make(fg.GENERIC_ID, **options) for _ in range(count)]
    actions = np.random.default_rng(5).uniform(-20.0, 20.0, (steps, count, 2))
    obs, infos = vector.reset(seed=11)
    single = [env.reset(seed=11 + i) for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.array([o for o, _ in single]))
    done = np.zeros(count, dtype=bool)
    for t in range(steps):
        obs, rewards, terminated, truncated, infos = vector.step(actions[t])
        for i, env in enumerate(singles):
            if done[i]:  # next-step autoreset: this step resets, the action is ignored
                o, info = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(actions[t, i])
            np.testing.assert_array_equal(obs[i], o)
            np.testing.assert_array_equal(infos["state"][i], info["state"])
            np.testing.assert_array_equal(infos["voltage"][i], info["voltage"])
            for key in ("mrse", "total_variation", "clipped_periods", "max_abs_error",
                        "sample", "noise_seed"):
                np.testing.assert_array_equal(infos[key][i], info[key])
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            done[i] = te or tr
        if t == 21:
            assert vector.unwrapped.plant_params == tuple(e.unwrapped.plant_params
                                                          for e in singles)
    assert len(set(vector.unwrapped.plant_params)) == count  # one draw per environment


def test_vector_steps_never_change_what_the_caller_holds_and_refill_what_it_dropped():
    """Exact: the arrays of one step keep their values however many steps follow."""
    from flexjoint_mj.gym.vector import _Outputs

    count = 4
    vector = gym.make_vec(fg.GENERIC_ID, num_envs=count, vectorization_mode="vector_entry_point",
                          plant="analytic", duration_s=0.01)
    actions = np.random.default_rng(2).uniform(-20.0, 20.0, (30, count, 2))
    obs, infos = vector.reset(seed=0)
    held = vector.step(actions[0])
    # Held whole, through a view, and through the info dict alone.
    view, info_only = held[0][1:3, 1:5], vector.step(actions[1])[4]
    before = [np.copy(a) for a in (*held[:4], view)]
    before_info = {key: np.copy(value) for key, value in info_only.items()}
    addresses = set()
    for action in actions[2:]:  # past the end of the episode: autoresets too
        step = vector.step(action)
        addresses.add(step[0].__array_interface__["data"][0])
        del step
    for kept, value in zip((*held[:4], view), before, strict=True):
        np.testing.assert_array_equal(kept, value)
    for key, value in before_info.items():
        np.testing.assert_array_equal(info_only[key], value)
    # Dropped at once, a step's arrays are filled again by a later step: the pool's
    # sets, not one new allocation per step.
    assert len(addresses) <= _Outputs.KEEP


def test_observation_measures_and_info_holds_the_truth():
    scenario = with_duration(get_scenario("tracking"), 0.6)
    env = gym.make(fg.GENERIC_ID, plant="analytic", plant_error=0.3, feedforward=True,
                   duration_s=0.6)
    obs, info = env.reset(seed=2)
    assert env.unwrapped.observation_fields[-2:] == fg.FEEDFORWARD_FIELDS
    nominal = scenario_feedforward("flatness", scenario, env.unwrapped.settings.plant_params)
    time_s, q_ref, dq_ref = scenario.sampled_reference()
    for k in range(1, 601):
        obs, reward, _, _, info = env.step(np.full(2, 3.0))
        x = info["state"]
        # Ideal sensors: the observation is the state's angles and link speeds (exact).
        np.testing.assert_array_equal(obs[1:7], x[[0, 1, 2, 3, 4, 5]])
        np.testing.assert_array_equal(obs[7:11], np.r_[q_ref[k], dq_ref[k]])
        # The feed-forward is the nominal model's, whatever plant was drawn.
        np.testing.assert_array_equal(obs[13:15], nominal[k])
        weights = fg.RewardWeights()
        error = q_ref[k] - x[0:2]
        # A constant 3 V on both motors: no variation, an effort of 2 · 3² V².
        expected = -(weights.error_per_rad2 * error @ error + weights.effort_per_v2 * 18.0)
        assert reward == pytest.approx(expected, rel=1e-12)  # rounding of the sum's order
    assert obs[0] == time_s[600]
    np.testing.assert_array_equal(info["voltage"], [3.0, 3.0])
    assert env.unwrapped.plant_params != env.unwrapped.settings.plant_params


def test_divergence_terminates_and_the_episode_must_be_reset():
    env = gym.make(fg.GENERIC_ID, plant="analytic", limits={"angle_rad": 0.05})
    env.reset(seed=0)
    for _ in range(5000):
        obs, reward, terminated, truncated, info = env.step(np.array([40.0, -40.0]))
        if terminated:
            break
    assert terminated and not truncated
    assert np.max(np.abs(info["state"][0:2])) >= 0.05
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_truncated_at_the_scenario_end_and_voltage_saturated_after_the_disturbance():
    env = gym.make(fg.GENERIC_ID, plant="analytic", disturbance=4.0, duration_s=0.8)
    env.reset(seed=0)
    for k in range(800):
        _, _, terminated, truncated, info = env.step(np.array([39.0, -39.0]))
        assert truncated == (k == 799) and not terminated
        pulse = 4.0 if 0.7 <= k * 1e-3 < 0.7 + 0.6 else 0.0  # the paper's first pulse
        np.testing.assert_array_equal(info["voltage"], [min(39.0 + pulse, 40.0), -39.0 + pulse])
    assert info["clipped_periods"] == 100


@pytest.mark.parametrize("keywords, error", [
    ({"plant": "lumped"}, ValueError),
    ({"sensors": 3}, TypeError),
    ({"delay_s": 0.0015}, ValueError),
    ({"plant_error": 1.5}, ValueError),
    ({"rotor_mount": "link", "plant": "analytic"}, ValueError),
    ({"render_mode": "human"}, ValueError),
    ({"reward": {"error_per_rad2": -1.0}}, ValueError),
    ({"feedforward": "lqr"}, ValueError),
])
def test_bad_keywords_are_refused_naming_them(keywords, error):
    with pytest.raises(error, match="(?i)" + next(iter(keywords)).split("_")[0]):
        fg.FlexJointEnv("tracking", **keywords)


def test_bad_actions_are_refused():
    env = fg.FlexJointEnv("setpoint", plant="analytic", duration_s=0.01)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_record_video_films_an_episode_headless(tmp_path, rendering):
    import imageio_ffmpeg
    from gymnasium.wrappers import RecordVideo

    env = gym.make(fg.GENERIC_ID, plant="mujoco", render_mode="rgb_array", duration_s=0.04,
                   render_size=(160, 120))
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda episode: True,
                      disable_logger=True)
    policy = fg.as_policy(shipped_controller("it2", "tracking"), env)
    _run_episode(env, policy)
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert meta["size"] == (160, 120)
    assert len(frames) == 41  # the reset's frame and one per step
    assert max(np.ptp(f) for f in frames) > 50  # an image, not a blank


def test_the_training_example_scores_gains_on_the_vector_env():
    sys.path.insert(0, str(ROOT / "examples" / "gym"))
    try:
        import train_linear_policy as example
    finally:
        sys.path.remove(str(ROOT / "examples" / "gym"))
    options = dict(example.ENV_OPTIONS, duration_s=0.3, limits={"angle_rad": 0.5})
    env = gym.make_vec(fg.GENERIC_ID, num_envs=3, vectorization_mode="vector_entry_point",
                       **options)
    gains = np.stack([example.START_MEAN, example.START_MEAN, -20.0 * example.START_MEAN])
    figures = example.run_gains(env, gains, [1, 1, 1])
    # Equal gains on equal draws score equally (exact: the same numbers); positive
    # feedback throws the arm past the angle limit and scores -inf.
    assert figures["return"][0] == figures["return"][1] and np.isfinite(figures["return"][0])
    assert figures["return"][2] == -np.inf
    assert 0.0 < figures["mrse"][0] < 0.1  # rad: the start tracks, sagging a few 0.01 rad
