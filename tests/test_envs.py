"""The Gymnasium environment: API conformance, determinism, equality with simulate, divergence, vectors."""

import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hydromj.envs
from hydromj.controllers import make_controller
from hydromj.envs import HydroArmEnv
from hydromj.controllers.nominal import NominalModel
from hydromj.params import PlantConfig
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate

NOISY = PlantConfig().replace(**{"sensors.encoder_resolution": 2 * np.pi / 4096, "sensors.velocity_noise": 1e-3,
                                 "sensors.pressure_noise": 1e4})
RANGES = {"payload": (0.0, 40.0), "leakage_scale": (0.5, 2.0), "bulk_modulus_scale": (0.8, 1.2),
          "link_mass_scale": (0.8, 1.2), "initial_offset": (-0.02, 0.02)}


def rollout(env, seed, steps, action_seed=0, scale=0.02):
    """Observations, rewards and infos of ``steps`` small random residual actions after reset(seed)."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards, infos = [], []
    for _ in range(steps):
        obs, r, terminated, truncated, info = env.step((scale * rng.standard_normal(3)).astype(np.float32))
        out.append(obs)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards), infos


def test_env_checker_passes_without_warnings():
    for env in (HydroArmEnv(base="bsmc", config=NOISY, randomize=RANGES, duration=0.5),
                HydroArmEnv(duration=0.5, normalize_observation=True)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # any complaint of the checker fails the test, except that
            # the observation Box is unbounded, as Gymnasium's own MuJoCo environments declare it
            warnings.filterwarnings("ignore", message=".*infinity. This is probably too")
            check_env(env, skip_render_check=True)


def test_registered_ids_and_truncation_at_the_scenario_duration():
    gym.register_envs(hydromj.envs)
    env = gym.make("hydromj/HydroArmSim-v0", base="bsmc")
    assert env.spec.max_episode_steps == 2000 and env.unwrapped.scenario.name == "sim"
    assert env.unwrapped.metadata["render_fps"] == 100 and env.unwrapped.dt == 0.01
    short = gym.make("hydromj/HydroArm-v0", base="bsmc", duration=0.3)
    short.reset(seed=1)
    ends = [short.step(np.zeros(3, np.float32))[2:4] for _ in range(30)]
    assert ends[-1] == (False, True) and all(e == (False, False) for e in ends[:-1])


def test_same_seed_same_episode_bit_for_bit_and_another_seed_differs():
    make = lambda: HydroArmEnv(base="absmc", config=NOISY, randomize=RANGES, duration=0.5)  # noqa: E731
    a, b = rollout(make(), 7, 50), rollout(make(), 7, 50)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    env = make()
    c = rollout(env, 8, 50)
    assert not np.array_equal(a[0][0], c[0][0])  # the start pose offset and the noise differ
    # reset without a seed continues the generator: a new episode, not a replay of the last
    d = rollout(env, None, 5)
    assert not np.array_equal(c[0][:6], d[0][:6])


@pytest.mark.parametrize("base,scenario,schedule,noisy", [("bsmc", "exp", None, False),
                                                          ("bsmc", "sim", ((0.0, 0.0), (0.5, 30.0)), False),
                                                          ("absmc", "exp", None, False), ("bsmc", "exp", None, True)])
def test_zero_residual_reproduces_simulate_bit_for_bit(base, scenario, schedule, noisy):
    cfg = NOISY if noisy else PlantConfig()
    if schedule is not None:
        cfg = cfg.replace(**{"payload.schedule": schedule})
    env = HydroArmEnv(scenario=scenario, config=cfg, base=base, duration=1.0)
    obs, _ = env.reset(seed=11)  # without randomisation the sensor noise is simulate(seed=11)'s
    rows, commands, loads, true_q = [obs], [], [], [env.plant.joint_positions]
    while True:
        obs, _, terminated, truncated, info = env.step(np.zeros(3, np.float32))
        rows.append(obs)
        commands.append(info["command"])
        loads.append(info["payload"])
        true_q.append(info["error"] + obs[12:15])
        if terminated or truncated:
            break
    assert not terminated
    rows = np.array(rows)
    for loop in ("python",) if noisy else ("python", "compiled"):
        run = simulate(make_controller(base, NominalModel.from_config(cfg), cfg.sim.ctrl_dt), get_scenario(scenario),
                       cfg, duration=1.0, loop=loop, seed=11)
        assert run.meta["loop"] == loop and len(run.time) == len(rows)
        assert np.array_equal(np.array(commands), run.command[:-1])
        assert np.array_equal(np.array(loads), run.payload[1:])
        assert np.allclose(np.array(true_q), run.position, rtol=0, atol=1e-15)
        if noisy:  # the observation is what the sensors told the controller; the run logs the true state
            assert not np.array_equal(rows[:, 0:3], run.position)
            assert np.all(np.abs(rows[:, 0:3] - run.position) <= np.pi / 4096 + 1e-12)
            continue
        for i, name in enumerate(("position", "velocity", "head_pressure", "rod_pressure", "reference",
                                  "reference_velocity")):
            assert np.array_equal(rows[:, 3 * i:3 * i + 3], getattr(run, name)), (loop, name)


def test_diverging_actions_terminate_with_a_reason_and_finite_observations():
    env = HydroArmEnv(duration=5.0)
    env.reset(seed=0)
    for k in range(500):
        a = np.array([1.0, -1.0, 1.0 if (k // 3) % 2 else -1.0], np.float32)  # bang-bang on the cylinder
        obs, reward, terminated, truncated, info = env.step(a)
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        if terminated:
            break
    assert terminated and not truncated
    assert "joint" in info["reason"] and " s " in info["reason"]
    assert reward < -env.termination_penalty / 2
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, np.float32))
    # a non-finite action is a termination too, before any physics runs
    env.reset(seed=0)
    obs, _, terminated, _, info = env.step(np.array([0.0, np.nan, 0.0], np.float32))
    assert terminated and "non-finite valve command" in info["reason"] and "joint 2" in info["reason"]
    assert np.all(np.isfinite(obs))


def test_action_scaling_and_the_valve_through_the_plant():
    env = HydroArmEnv(duration=1.0)
    assert env.max_voltage == 20.0
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.25, 0.0, 0.0], np.float32))
    assert np.array_equal(info["command"], [5.0, 0.0, 0.0])
    limited = HydroArmEnv(config=PlantConfig().replace(**{"hydraulics.valve_limit": 8.0}), duration=1.0)
    assert limited.max_voltage == 8.0
    # driven by valve 1 alone, joint 1 moves in the command's direction, faster for a larger command
    speeds = []
    for a1 in (0.05, 0.1, -0.1):
        env.reset(seed=0)
        for _ in range(10):
            obs, *_ = env.step(np.array([a1, 0.0, 0.0], np.float32))
        speeds.append(obs[3])
    assert 0 < speeds[0] < speeds[1] and speeds[2] < 0


def test_randomised_leakage_acts_in_the_plant():
    drift = []
    for scale in (0.2, 5.0):
        env = HydroArmEnv(duration=1.0, randomize={"leakage_scale": (scale, scale)})
        obs0, _ = env.reset(seed=0)
        for _ in range(40):  # valves closed: only the leak lets the loaded joints sag
            obs, *_ = env.step(np.zeros(3, np.float32))
        drift.append(abs(obs[2] - obs0[2]))
    assert drift[1] > 5 * drift[0]


def test_reset_draws_within_the_ranges_and_rebuilds_only_what_changed():
    env = HydroArmEnv(base="bsmc", randomize=RANGES, duration=0.2)
    seen = []
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        d = env.draw
        assert 0 <= d.payload <= 40 and info["payload"] == d.payload
        assert info["draw"] == d.as_dict() and set(info["draw"]) == set(RANGES)  # what the episode drew, in info
        assert all(0.8 <= s <= 1.2 for s in d.link_mass_scale)
        assert np.all(np.abs(obs[:3] - obs[12:15]) <= 0.02)
        assert env.controller.nominal.hydraulics.bulk_modulus == pytest.approx(1.25e9 * d.bulk_modulus_scale)
        seen.append(d.payload)
    assert len(set(seen)) == 4
    with pytest.raises(ValueError, match="unknown randomisation"):
        HydroArmEnv(randomize={"gravity": (9, 10)})
    with pytest.raises(ValueError, match="unknown base"):
        HydroArmEnv(base="lqr")


def test_normalised_observation_is_the_documented_map():
    raw, norm = HydroArmEnv(duration=0.5), HydroArmEnv(duration=0.5, normalize_observation=True)
    o_raw, o_norm = rollout(raw, 3, 10, scale=0.1)[0], rollout(norm, 3, 10, scale=0.1)[0]
    ps, pt = 100e5, 3e5
    assert np.allclose(o_norm[:, :3], o_raw[:, :3] / np.pi)
    assert np.allclose(o_norm[:, 3:6], o_raw[:, 3:6])
    assert np.allclose(o_norm[:, 6:12], (o_raw[:, 6:12] - (ps + pt) / 2) / ((ps - pt) / 2))
    assert np.all(np.abs(o_norm[:, 6:12]) < 1)


def test_pickles_and_renders_the_arm_with_its_ghost():
    env = HydroArmEnv(base="pid", duration=0.5, render_mode="rgb_array", width=96, height=64)
    clone = pickle.loads(pickle.dumps(env))
    assert np.array_equal(rollout(env, 2, 5)[0], rollout(clone, 2, 5)[0])
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (64, 96, 3) and first.dtype == np.uint8 and first.std() > 0
    for _ in range(20):
        env.step(np.array([1.0, 1.0, 0.0], np.float32))
    assert not np.array_equal(env.render(), first)  # the arm moved off its ghost
    env.close()
    made = gym.make("hydromj/HydroArm-v0", duration=0.3, render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's render checks too
        warnings.filterwarnings("ignore", message=".*infinity. This is probably too")
        check_env(made.unwrapped)
    made.close()


def test_sync_vector_env_equals_each_env_alone():
    seeds = [0, 1, 2]
    vec = gym.make_vec("hydromj/HydroArm-v0", num_envs=3, vectorization_mode="sync", base="bsmc", duration=0.3,
                       randomize={"payload": (0.0, 40.0)}, config=NOISY)
    obs, _ = vec.reset(seed=seeds)
    rng = np.random.default_rng(5)
    actions = [(0.02 * rng.standard_normal((3, 3))).astype(np.float32) for _ in range(20)]
    rows = [obs]
    for a in actions:  # the three plants step interleaved, one after another
        obs, *_ = vec.step(a)
        rows.append(obs)
    rows = np.array(rows)
    assert not np.array_equal(rows[:, 0], rows[:, 1])
    for i, seed in enumerate(seeds):
        env = HydroArmEnv(base="bsmc", duration=0.3, randomize={"payload": (0.0, 40.0)}, config=NOISY)
        alone = [env.reset(seed=seed)[0]] + [env.step(a[i])[0] for a in actions]
        assert np.array_equal(rows[:, i], np.array(alone)), i
    vec.close()


def test_async_vector_env_matches_sync():
    kwargs = dict(num_envs=2, base="pid", duration=0.2)
    actions = np.full((2, 3), 0.01, np.float32)
    out = {}
    for mode in ("sync", "async"):
        vec = gym.make_vec("hydromj/HydroArm-v0", vectorization_mode=mode, **kwargs)
        vec.reset(seed=4)
        for _ in range(5):
            obs, *_ = vec.step(actions)
        out[mode] = obs
        vec.close()
    assert np.array_equal(out["sync"], out["async"])


def test_the_learning_example_improves_on_pid(capsys):
    from script_helpers import load_example

    example = load_example("learn_residual")
    assert example.main(["--iterations", "2", "--population", "6", "--elite", "3", "--duration", "1"]) == 0
    assert "return" in capsys.readouterr().out


def test_importing_and_stepping_sets_up_no_rendering():
    code = ("import os, sys, gymnasium as gym, hydromj.envs\n"
            "env = gym.make('hydromj/HydroArm-v0'); env.reset(seed=0); env.step(env.action_space.sample())\n"
            "assert 'hydromj.outputs.video' not in sys.modules and 'MUJOCO_GL' not in os.environ\n"
            "assert not [m for m in sys.modules if m.startswith(('OpenGL', 'mujoco.egl', 'mujoco.osmesa'))]\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=Path(__file__).resolve().parent.parent)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(duration=0), "at least 2 control periods"), (dict(duration=-1), "at least 2"),
    (dict(duration=float("nan")), "must be finite"), (dict(duration=1e9), "at most 3600 s"),
    (dict(tracking_weight=-100), "tracking_weight must be finite and non-negative"),
    (dict(tracking_weight=float("nan")), "tracking_weight must be finite"),
    (dict(tracking_weight=[1, 2]), "tracking_weight must be a number or three"),
    (dict(effort_weight=-1), "effort_weight"), (dict(width=0), "width must be"), (dict(height=1.5), "height"),
])
def test_construction_refuses_what_the_simulator_refuses(kwargs, needle):
    """Issue 20 item 9: duration 0/-1/NaN/1e9 (a 745 GiB allocation), negative or NaN weights, width = 0."""
    from hydromj.envs.hydro_arm import HydroArmEnv

    with pytest.raises(ValueError, match=needle):
        HydroArmEnv(**kwargs)


@pytest.mark.parametrize("action", [np.zeros(2), 0.0, np.zeros((3, 1))])
def test_an_action_of_the_wrong_shape_is_a_value_error(action):
    from hydromj.envs.hydro_arm import HydroArmEnv

    env = HydroArmEnv(duration=1.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(action)


def test_the_readmes_zero_residual_returns_are_what_an_episode_returns():
    """The README quotes a whole `exp` episode's return with a zero residual on each base; each number is
    rerun here at the precision it is printed with, so the README cannot drift from the environment."""
    import re

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    sentence = re.search(r"zero residual returns (.*?) on ABSMC", " ".join(readme.split()))
    assert sentence, "the README's sentence on the zero-residual returns moved"
    quoted = re.findall(r"(-?[\d.]+) on (Table 2's PID|the tuned PID|BSMC|ABSMC)", sentence.group(0))
    bases = {"Table 2's PID": ("pid", {"preset": "paper"}), "the tuned PID": ("pid", {}),
             "BSMC": ("bsmc", {}), "ABSMC": ("absmc", {})}
    assert sorted(name for _, name in quoted) == sorted(bases)
    # the environment's own docstring says the same (it had kept older numbers)
    doc = re.search(r"with a zero residual: (.*?)\.\s", " ".join(HydroArmEnv.__doc__.split()))
    assert doc, "the environment docstring's sentence on the zero-residual returns moved"
    in_doc = dict((name, text) for name, text in re.findall(r"(PID `paper`|the tuned PID|BSMC|ABSMC) (-?[\d.]+)",
                                                              doc.group(1)))
    in_readme = {name: text for text, name in quoted}
    assert in_doc == {"PID `paper`": in_readme["Table 2's PID"], "the tuned PID": in_readme["the tuned PID"],
                      "BSMC": in_readme["BSMC"], "ABSMC": in_readme["ABSMC"]}
    for text, name in quoted:
        base, kwargs = bases[name]
        env = gym.make("hydromj/HydroArmExp-v0", base=base, **kwargs)
        env.reset(seed=0)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(np.zeros(3, np.float32))
            total += reward
            done = terminated or truncated
        env.close()
        digits = len(text.split(".")[1]) if "." in text else 0
        assert round(total, digits) == float(text), (name, total, text)


@pytest.mark.parametrize("kwargs, needle", [
    ({"residual_scale": 2.0}, "residual_scale applies to a base controller and there is none"),
    ({"preset": "paper"}, "preset applies to a base controller"),
    ({"gains": {"kp": 1.0}, "residual_scale": 2.0}, "residual_scale, gains apply to a base controller"),
])
def test_base_controller_arguments_without_a_base_are_refused(kwargs, needle):
    """Without base= the action is max_voltage volts per unit, and residual_scale was silently ignored (a user
    believed the action scaled by 2 V when it was 20 V); so were preset and gains."""
    with pytest.raises(ValueError, match=needle):
        HydroArmEnv(**kwargs)
    env = HydroArmEnv(base="pid", **kwargs)  # with a base each is taken: the base controller is built at reset
    env.reset(seed=0)
    assert env.controller is not None and env.residual_scale == kwargs.get("residual_scale", env.max_voltage)
    env.close()
    HydroArmEnv(gains={}).close()  # an empty table asks nothing of a base


def test_a_scenario_of_the_wrong_type_is_refused_as_simulate_refuses_it():
    with pytest.raises(TypeError, match="scenario: expected a Scenario or a scenario's name or file, got int"):
        HydroArmEnv(scenario=3)
    with pytest.raises(TypeError, match="got NoneType"):
        HydroArmEnv(scenario=None)


def test_a_dict_config_is_refused_by_the_environment():
    with pytest.raises(TypeError, match="config: expected a PlantConfig"):
        HydroArmEnv(config={"payload": {"newtons": 3.0}})


def test_a_base_controllers_preset_and_gains_are_checked_at_construction():
    """They were checked only when reset() built the controller, so a typo surfaced at the first episode."""
    from hydromj.controllers import ControllerLoadError

    with pytest.raises(ControllerLoadError, match="base: pid: unknown preset 'nosuch'"):
        HydroArmEnv(base="pid", preset="nosuch")
    with pytest.raises(ControllerLoadError, match="base: bsmc: gain 'lam1' must be finite"):
        HydroArmEnv(base="bsmc", gains={"lam1": float("nan")})


def test_a_reference_that_leaves_a_joints_range_is_refused_as_simulate_refuses_it(tmp_path):
    t = np.arange(0, 3.0001, 0.01)
    rows = "\n".join(f"{x:.2f},0,{20 + 150 * np.sin(np.pi * x / 3):.6f},40" for x in t)
    (tmp_path / "swing.csv").write_text("time,q1_deg,q2_deg,q3_deg\n" + rows + "\n")
    with pytest.raises(ValueError, match="the reference leaves joint 2's range"):
        HydroArmEnv(scenario=str(tmp_path / "swing.csv"), duration=2.0)
    HydroArmEnv(scenario=str(tmp_path / "swing.csv"), duration=0.4).close()  # before it leaves


@pytest.mark.parametrize("payload, needle", [(True, "non-negative weight in newtons, got True"),
                                             (250.0, "at most 200 N")])
def test_a_payload_the_plant_refuses_is_refused_by_the_environment(payload, needle):
    """The environment had its own payload check: True ran as 1 N and 250 N past the config's limit."""
    with pytest.raises(ValueError, match=needle):
        HydroArmEnv(payload=payload)
