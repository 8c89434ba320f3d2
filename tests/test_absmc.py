"""ABSMC against eqs 25-42: networks, Taylor Jacobians, signs of the adaptive laws, switching gains."""

import dataclasses

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.controllers.absmc import ABSMC, N_NODES, rbf_forward, rbf_rates, switching_gain_rate
from hydromj.controllers.bsmc import BSMC
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig, SimParams
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate
from hydromj.controllers.nominal import NominalModel

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)
M0 = Measurements(0.0, np.array([0.1, 0.5, 0.9]), np.array([0.2, -0.1, 0.3]),
                  np.array([40e5, 45e5, 55e5]), np.array([35e5, 40e5, 30e5]))
REF = Reference(np.array([0.12, 0.48, 0.95]), np.array([0.25, -0.05, 0.2]), np.array([0.5, -0.3, 0.1]))
FROZEN = dict(gamma_w1=0.0, gamma_m1=0.0, gamma_s1=0.0, gamma_w2=0.0, gamma_m2=0.0, gamma_s2=0.0,
              kappa1=(0.0, 0.0, 0.0), kappa2=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("preset", ["paper", "tuned-1e-4", "tuned-10ms"])
def test_zero_weights_first_step_equals_bsmc(preset):
    """Remark 5: weights start at zero, so the first command is BSMC's with the same gains."""
    a = make_controller("absmc", NOM, 1e-3, preset=preset)
    b = make_controller("bsmc", NOM, 1e-3, preset=preset,
                        **{k: ABSMC.PRESETS[preset][k] for k in BSMC.PRESETS[preset]})
    np.testing.assert_allclose(a.step(0.0, REF, M0), b.step(0.0, REF, M0), rtol=1e-12)
    np.testing.assert_allclose(a.signals()["d1_hat"], 0.0)
    assert a.w1.shape == (3, N_NODES) and a.m1.shape == (3, N_NODES, 3) and a.m2.shape == (3, N_NODES, 2)


def test_robust_gains_grow_outside_shrink_inside_never_negative():
    kw = dict(FROZEN, kappa1=(1.0, 1.0, 1.0), kappa2=(1.0, 1.0, 1.0), gamma_eta1=1.0, gamma_eta2=1e-3,
              eps1=(1e-6, 10.0, 10.0), eps2=(1e-6, 1e9, 1e9), eps1_ratio=1e-9, eps2_ratio=1e-9,
              eta1=(5.0, 5.0, 1e-3), eta2=(5.0, 5.0, 1e-3),
              eta1_min=0.0, eta2_min=0.0, eta1_max=np.inf, eta2_max=np.inf,   # the law itself, unprojected
              eps_loop=0)                                                      # per joint (the loops' test above)
    c = make_controller("absmc", NOM, 0.01, preset="paper", **kw)
    c.step(0.0, REF, M0)
    s1, s2 = np.abs(c.signals()["s1"]), np.abs(c.signals()["s2"])
    eta1, eta2 = c.signals()["eta1"], c.signals()["eta2"]
    assert np.isclose(eta1[0], 5.0 + 0.01 * s1[0]) and np.isclose(eta2[0], 5.0 + 1e-5 * s2[0])   # grow
    assert np.isclose(eta1[1], 5.0 - 0.01 * s1[1]) and np.isclose(eta2[1], 5.0 - 1e-5 * s2[1])   # shrink
    for _ in range(200):
        c.step(0.0, REF, M0)
    assert c.signals()["eta1"][2] == 0.0 and c.signals()["eta2"][2] == 0.0                       # clamped


def test_weights_move_to_cancel_a_disturbance():
    """A joint that lags (s1 < 0: the arm needs more torque) makes D1hat grow positive (added in 33);
    a force above its demand (s2 > 0) makes D2hat grow positive (subtracted in 34)."""
    lag = Reference(M0.joint_positions + 0.01, M0.joint_velocities + 0.05, np.zeros(3))
    c = make_controller("absmc", NOM, 1e-3, preset="paper", **dict(FROZEN, gamma_w1=100.0))
    for _ in range(20):
        c.step(0.0, lag, M0)
    sig = c.signals()
    assert np.all(sig["s1"] < 0) and np.all(sig["d1_hat"] > 0)
    # torque loop alone (position network frozen, so x3d and the sign of s2 stay fixed)
    c = make_controller("absmc", NOM, 1e-3, preset="paper", **dict(FROZEN, gamma_w2=100.0), scale2=(1e5, 1e5, 1e6))
    c.step(0.0, lag, M0)
    s2_first = c.signals()["s2"]
    for _ in range(20):
        c.step(0.0, lag, M0)
    sig = c.signals()
    assert np.all(np.sign(sig["s2"]) == np.sign(s2_first))
    assert np.all(np.sign(sig["d2_hat"]) == np.sign(s2_first)) and np.all(np.abs(sig["d2_hat"]) > 0)


def test_torque_network_learns_the_pose_dependent_valve_offset():
    """On the sampled-data loops BSMC's integral carries the valve offset joint 3 needs (leakage flow);
    it varies along the trajectory, so the integral lags it. ABSMC's torque-loop network (reference-state
    inputs, adapted on s1) learns that variation in the second period: its output follows the BSMC
    integral's valve term (correlation > 0.8) and ABSMC's own integral is left to vary less than half as much.
    The load estimator is off in both (load_tau = 0): it would supply most of that offset itself
    (tests/test_load_estimator.py); so are ABSMC's learning gates (start-up delay, dead zone), which hold
    joint 3's learning back where the estimators leave little to learn (tests/test_load_estimator.py).
    """
    cfg = dataclasses.replace(CFG, sim=SimParams(ctrl_dt=1e-2))
    nom = NominalModel.from_config(cfg)
    runs = {}
    for name in ("bsmc", "absmc"):
        gates = dict(learn_after=0.0, learn_error_min=0.0) if name == "absmc" else {}
        c = make_controller(name, nom, 1e-2, load_tau=0.0, **gates)
        runs[name] = (c, simulate(c, get_scenario("exp"), cfg, duration=20.0, payload_schedule=((0.0, 20.0),)))
        assert runs[name][1].status == "ok", runs[name][1].message
    ki = runs["bsmc"][0].params["ki_valve"][2]
    late = runs["bsmc"][1].time >= 10.0
    integral = {n: ki * np.cumsum(r.error[:, 2])[late] * 1e-2 for n, (_, r) in runs.items()}
    learned = runs["absmc"][1].signals["d2_hat"][late, 2]
    assert np.corrcoef(learned, integral["bsmc"])[0, 1] > 0.8
    assert np.ptp(integral["absmc"]) < 0.7 * np.ptp(integral["bsmc"])
    assert np.ptp(learned) > 0.3 * np.ptp(integral["bsmc"])


def test_staggered_grid_centres_hold_an_offset_of_the_velocity_alone():
    """A flow-gain error asks for a valve offset proportional to qd_d. On exp joint 1's path, a circle in the
    networks' scaled plane, Gaussians of one width centred on the diagonal are symmetric in their two inputs,
    so the best weights leave the offset's antisymmetric half, (y - x)/2, as error (1/sqrt 2 of its RMS); on the
    staggered grid they fit it to a few %."""
    from hydromj.controllers.absmc import STAGGERED_GRID
    angle = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    plane = 0.85 * np.column_stack([np.cos(angle), np.sin(angle)])
    offset = plane[:, 1]                                   # proportional to the scaled qd_d
    diagonal = np.repeat(np.linspace(-1.0, 1.0, N_NODES)[:, None], 2, axis=1)
    residual = {}
    for name, centres in (("diagonal", diagonal), ("staggered", STAGGERED_GRID)):
        mu = np.exp(-np.sum(((plane[:, None, :] - centres[None]) / 0.5) ** 2, axis=2))
        weights = np.linalg.lstsq(mu, offset, rcond=None)[0]
        residual[name] = np.sqrt(np.mean((mu @ weights - offset) ** 2)) / np.sqrt(np.mean(offset ** 2))
    assert residual["diagonal"] > 0.99 / np.sqrt(2.0) and residual["staggered"] < 0.05, residual
    c = make_controller("absmc", NOM, 1e-2)   # the 10 ms preset's: joints 1-2 on the grid, joint 3 on the diagonal
    np.testing.assert_array_equal(c.m2[:2], np.broadcast_to(STAGGERED_GRID, (2, N_NODES, 2)))
    np.testing.assert_array_equal(c.m2[2], diagonal)


def test_the_network_takes_over_a_flow_gain_error_from_the_integral():
    """Nominal flow gain 0.8x the plant's (issue 18, item 5): the valves give 25 % more flow than BSMC believes,
    an offset proportional to qd_d that BSMC's integral surface follows with a lag. ABSMC's joints 1-2 learn
    the integral's share of the command: their error is at most 0.7x BSMC's, and their integral's share of
    the command in the last 10 s is under half BSMC's (RMS), the rest held by the network."""
    cfg = CFG.replace(**{"mismatch.flow_gain_scale": (0.8, 0.8, 0.8), "sim.ctrl_dt": 1e-2})
    nom = NominalModel.from_config(cfg)
    runs = {}
    for name in ("bsmc", "absmc"):
        c = make_controller(name, nom, 1e-2)
        runs[name] = simulate(c, get_scenario("exp"), cfg, duration=20.0, payload_schedule=((0.0, 20.0),))
        assert runs[name].status == "ok", runs[name].message
    ratio = (np.array(runs["absmc"].metrics()["rms_error_after_1s_deg"][:2])
             / np.array(runs["bsmc"].metrics()["rms_error_after_1s_deg"][:2]))
    assert np.all(ratio <= 0.7), ratio
    late = runs["bsmc"].time >= 10.0
    lam_i = np.asarray(BSMC.PRESETS["tuned-10ms"]["lam_i"])[:2]
    # z1's share reaches the valve as F1 lam_i z1 / F2: compare z1 itself (the same F1/F2 in both runs)
    z1 = {n: lam_i * np.cumsum(r.error[:, :2], axis=0)[late] * 1e-2 for n, r in runs.items()}
    rms = {n: np.sqrt(np.mean(v ** 2, axis=0)) for n, v in z1.items()}
    assert np.all(rms["absmc"] < 0.5 * rms["bsmc"]), rms
    assert np.all(np.abs(runs["absmc"].signals["d2_hat"][late, :2]).max(axis=0) > 0.5)   # volts it holds


def test_a_held_reference_is_left_to_the_integral():
    """A (30, 30, -100) N step at the tool while the reference holds still: the network learning the integral's
    share there would make a double integrator of the two (recovery 0.58 s with a 27 % overshoot); with the
    speed gate joints 1-2 recover as BSMC's do and their networks hold no weight."""
    from hydromj.analysis import response as R
    scenario = get_scenario("tool_force")
    t0 = min(w.start for w in scenario.events)
    recovery = {}
    for name in ("bsmc", "absmc"):
        c = make_controller(name, NOM, CFG.sim.controller_dt)
        r = simulate(c, scenario, CFG, duration=scenario.duration)
        assert r.status == "ok", r.message
        e = np.degrees(r.position - r.reference)
        recovery[name] = np.array([R.disturbance_response(r.time, e[:, j], t0)["recovery_time_s"] for j in (0, 1)])
    assert np.all(np.abs(r.reference_velocity[:, :2]) < 0.002)      # the case holds joints 1-2 still
    assert np.all(c.w2[:2] == 0.0)
    assert np.all(recovery["absmc"] <= 1.1 * recovery["bsmc"]), recovery


def test_joint_3_does_not_learn_where_the_reference_outruns_the_loop():
    """The benchmark's 0.2-20 Hz chirp (0.5 deg on joint 3): above ~1.7 Hz joint 3's error is the loop's dynamic
    lag, which a network of (q_d, qd_d) would hold as an offset. Gated on |qdd_d| <= 1 rad/s^2 its output stays
    within hundredths of a volt and its command reverses no more often than BSMC's; ungated it learns volts
    and reverses on far more steps."""
    cfg = CFG.replace(**{"sim.ctrl_dt": 1e-2})
    nom, scenario = NominalModel.from_config(cfg), get_scenario("chirp")
    runs = {}
    for key, name, gains in (("bsmc", "bsmc", {}), ("absmc", "absmc", {}),
                             ("ungated", "absmc", {"learn_accel_max": np.inf})):
        r = simulate(make_controller(name, nom, 1e-2, **gains), scenario, cfg, duration=scenario.duration)
        assert r.status == "ok", r.message
        late = r.time >= 1.0
        runs[key] = (r.metrics()["command_reversal_fraction"][2],
                     np.abs(r.signals["d2_hat"][late, 2]).max() if name == "absmc" else 0.0)
    fast_end = [abs(scenario.reference(t).acceleration[2]) for t in np.arange(15.0, 16.0, 0.01)]
    assert max(fast_end) > 1.0    # the sweep's fast end is gated
    assert runs["absmc"][0] <= runs["bsmc"][0] + 0.01 and runs["absmc"][1] < 0.25, runs
    assert runs["ungated"][0] > runs["bsmc"][0] + 0.05 and runs["ungated"][1] > 1.0, runs


def test_no_learning_on_joints_held_inside_an_encoder_count():
    """Behind the README encoder (0.0015 rad/count) joints 1-2 are projected onto the count's interval and held
    far inside it: the estimate's error there is the estimator's choice, so those joints' networks never learn."""
    cfg = CFG.replace(**{"sensors.encoder_resolution": 0.0015, "sim.ctrl_dt": 1e-2})
    c = make_controller("absmc", NominalModel.from_config(cfg), 1e-2)
    r = simulate(c, get_scenario("exp"), cfg, duration=3.0, payload_schedule=((0.0, 20.0),))
    assert r.status == "ok", r.message
    assert np.all(c.w2[:2] == 0.0) and np.any(c.w2[2] != 0.0)     # joint 3 (first-order correction) learns
    assert np.all(c.adaptive_state()["constant"][:2] == 0.0)     # nor does their constant node
    assert np.all(r.signals["d2_constant"][:, :2] == 0.0)


def test_signals_and_adaptive_state():
    c = make_controller("absmc", NOM, 1e-3)
    c.step(0.0, REF, M0)
    sig = c.signals()
    for k in ("eta1", "eta2", "w1_norm", "w2_norm", "d1_hat", "d2_hat", "torque_desired", "force_desired", "s1", "s2"):
        assert sig[k].shape == (3,)
    st = c.adaptive_state()
    assert st["m1"].shape == (3, N_NODES, 3) and st["sigma2"].shape == (3, N_NODES, 2)
    assert np.all(st["m2"] == c.centres[3:, :, :2])
    assert np.all(c.centres[3:, :, 2] == 0.0)    # the padded third input of the torque networks stays inert


@pytest.mark.parametrize("dt", [1e-2])
def test_paper_preset_diverges_cleanly(dt):
    cfg = dataclasses.replace(CFG, sim=SimParams(ctrl_dt=dt))
    c = make_controller("absmc", NominalModel.from_config(cfg), dt, preset="paper")
    r = simulate(c, get_scenario("sim"), cfg, duration=1.0)
    assert r.status == "diverged" and "joint" in r.message


@pytest.mark.parametrize("preset", ["paper", "tuned-10ms"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_updates_equal_the_readable_laws(preset, seed):
    """One kernel step from a random adaptive state, inputs and gains: the weights, centres, widths and
    robust gains it writes equal rbf_forward / rbf_rates / switching_gain_rate applied by hand, on the rows
    that learn on this step (every gate of the kernel applied by hand too; seed 1 gates joints 1 and 3 on the reference's acceleration,
    seed 2 holds joint 2's reference)."""
    from hydromj.controllers.absmc import GAINS, STATE

    rng = np.random.default_rng(seed)
    ref = REF if seed != 2 else Reference(REF.position, np.array([REF.velocity[0], 0.0, REF.velocity[2]]),
                                          REF.acceleration)
    gains = dict(gamma_w1=rng.uniform(1, 5), lambda_w1=rng.uniform(0, 0.1), gamma_m1=rng.uniform(0.1, 2),
                 lambda_m1=rng.uniform(0, 0.1), gamma_s1=rng.uniform(0.1, 2), lambda_s1=rng.uniform(0, 0.1),
                 gamma_w2=rng.uniform(1, 5), lambda_w2=rng.uniform(0, 0.1), gamma_m2=rng.uniform(0.1, 2),
                 lambda_m2=rng.uniform(0, 0.1), gamma_s2=rng.uniform(0.1, 2), lambda_s2=rng.uniform(0, 0.1),
                 kappa1=tuple(rng.uniform(0.1, 1, 3)), kappa2=tuple(rng.uniform(0.1, 1, 3)),
                 eps1=tuple(rng.uniform(1e-3, 1, 3)), eps2=tuple(rng.uniform(1e-3, 1, 3)))
    if preset != "paper":  # a gate these errors (~0.02 rad) straddle, so some rows learn and some hold
        gains["learn_error_max"] = 0.03
        if seed == 1:  # joints 1 and 3 held by the acceleration gate (joint 3 learning from the first step)
            gains.update(learn_after=0.0, learn_accel_max=(0.4, np.inf, 1.0))
            ref = Reference(REF.position, REF.velocity, np.array([REF.acceleration[0], REF.acceleration[1], 2.0]))
    dt = 1e-3
    drawn = dict(W=rng.normal(size=(6, N_NODES)), m1=rng.uniform(-1, 1, size=(3, N_NODES, 3)),
                 m2=rng.uniform(-1, 1, size=(3, N_NODES, 2)), s=rng.uniform(0.5, 2.0, size=(6, N_NODES, 3)),
                 eta=rng.uniform(0, 5, 6), z1=rng.normal(scale=1e-6, size=3))
    # the torque-loop networks' constant node: a drawn start and rate (drawn last: the draws above are unchanged)
    drawn["c"], gains["gamma_constant2"] = rng.normal(scale=0.1, size=3), tuple(rng.uniform(0.5, 2.0, 3))

    def built(z1):
        c = make_controller("absmc", NOM, dt, preset=preset, **gains)
        c.weights[:] = drawn["W"]
        c.centres[:3] = drawn["m1"]
        c.centres[3:, :, :2] = drawn["m2"]
        c.widths[:] = drawn["s"]
        c.eta1_hat[:], c.eta2_hat[:] = drawn["eta"][:3], drawn["eta"][3:]
        c.constant[:] = drawn["c"]
        STATE.view(c._s, "z1")[:] = z1  # the integral surface's state (its share of the command is learned)
        return c

    c = built(drawn["z1"])
    before = {k: v.copy() for k, v in dict(W=c.weights, m=c.centres, s=c.widths,
                                           eta=np.concatenate([c.eta1_hat, c.eta2_hat])).items()}
    q = M0.joint_positions + rng.normal(scale=0.02, size=3)
    meas = Measurements(0.0, q, M0.joint_velocities + rng.normal(scale=0.05, size=3), M0.head_pressures,
                        M0.rod_pressures)
    u = c.step(0.0, ref, meas)
    # the integral action's share of the command, measured as what the command loses with z1 = 0
    integral_share = u - built(np.zeros(3)).step(0.0, ref, meas)
    sig = c.signals()
    p = c.params
    g = c._g
    inv = GAINS.view(g, "inv_scale").reshape(6, 3)
    e, de = meas.joint_positions - ref.position, meas.joint_velocities - ref.velocity
    inputs = np.zeros((6, 3))
    inputs[:3] = np.column_stack([e, de, sig["s1"]])
    if p["state_inputs"] == 1:
        inputs[3:, 0] = ref.position - np.asarray(p["input_offset"])
        inputs[3:, 1] = ref.velocity
    else:
        inputs[3:, 0], inputs[3:, 1] = sig["force_error"], sig["s2"]
    inputs *= inv
    mu, r, out = rbf_forward(inputs, before["m"], before["s"], before["W"])
    np.testing.assert_allclose(out[:3], sig["d1_hat"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out[3:] + drawn["c"], sig["d2_hat"], rtol=1e-10, atol=1e-12)
    slide = np.concatenate([sig["s1"], sig["s1"] if p["learn_on_s1"] else sig["s2"]])
    signs = GAINS.view(g, "sign")
    on_integral = np.concatenate([np.zeros(3, bool), np.broadcast_to(np.asarray(p["learn_on_integral"]) != 0, (3,))])
    signed = np.where(on_integral, -np.concatenate([np.zeros(3), integral_share]), signs * slide)
    law = tuple(GAINS.view(g, k)[:, None] for k in ("gamma_w", "lambda_w", "gamma_m", "lambda_m", "gamma_s",
                                                     "lambda_s"))
    d_w, d_m, d_s = rbf_rates(mu, r, before["s"], before["W"], before["m"], signed,
                              (law[0], law[1], law[2][..., None], law[3][..., None], law[4][..., None],
                               law[5][..., None]))
    # rows that do not learn on this step (the torque-loop rows' gates; on this first step no command was at
    # the limit before, the leak estimate has not moved and no time has elapsed)
    frozen = np.zeros(6, dtype=bool)
    gate = lambda key: np.broadcast_to(np.asarray(p[key], dtype=float), (3,))
    frozen[3:] = ((np.abs(e) > gate("learn_error_max")) | (np.abs(e) < gate("learn_error_min"))
                  | (gate("learn_after") > 0.0) | (np.abs(ref.velocity) < gate("learn_speed_min"))
                  | (np.abs(ref.acceleration) > gate("learn_accel_max")))
    d_w[frozen], d_m[frozen], d_s[frozen] = 0.0, 0.0, 0.0
    if on_integral.any():  # the integral's share is there to learn on, and some joint learns it on this step
        assert np.all(np.abs(integral_share[:2]) > 1e-6) and not np.all(frozen[3:5])
    cmax, smin, smax = float(p["centre_max"]), float(p["sigma_min"]), float(p["sigma_max"])
    wmax = GAINS.view(g, "weight_max")[:, None]
    keep = frozen[:, None]
    np.testing.assert_allclose(c.weights, np.where(keep, before["W"], np.clip(before["W"] + dt * d_w, -wmax, wmax)),
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(c.centres, np.where(keep[..., None], before["m"],
                                                   np.clip(before["m"] + dt * d_m, -cmax, cmax)), rtol=1e-12, atol=1e-14)
    widths = np.where(keep[..., None], before["s"], np.clip(before["s"] + dt * d_s, smin, smax))
    widths[3:, :, 2] = before["s"][3:, :, 2]  # a torque row's padded third input (r = 0) is not stepped
    np.testing.assert_allclose(c.widths, widths, rtol=1e-12, atol=1e-14)
    # the constant node: the weights' law with mu = 1, on the torque rows, under the same gates and bound
    rate_c = GAINS.view(g, "gamma_constant") * (signed[3:] - GAINS.view(g, "lambda_w")[3:] * drawn["c"])
    np.testing.assert_allclose(c.constant, np.where(frozen[3:], drawn["c"],
                                                    np.clip(drawn["c"] + dt * rate_c, -wmax[3:, 0], wmax[3:, 0])),
                               rtol=1e-12, atol=1e-14)
    assert not np.all(frozen[3:]) or np.all(c.constant == drawn["c"])
    eps, eps0, rate = (GAINS.view(g, k) for k in ("eps", "eps0", "eta_rate"))
    d_eta = np.where(frozen, 0.0, switching_gain_rate(before["eta"], np.abs(slide), eps, eps0, rate,
                                                      loops=bool(p["eps_loop"])))
    lo, hi = GAINS.view(g, "eta_min"), GAINS.view(g, "eta_max")
    np.testing.assert_allclose(np.concatenate([c.eta1_hat, c.eta2_hat]),
                               np.where(frozen, before["eta"], np.clip(before["eta"] + dt * d_eta, lo, hi)),
                               rtol=1e-12, atol=1e-14)


def test_sigma_modification_keeps_the_weights_bounded():
    """The weight leakage (lambda_w) is what bounds W: with it dropped, a constant sliding error makes the
    weights grow without bound; with it they settle (Gamma (mu s - lambda W) = 0 at W = mu s / lambda)."""
    ref = Reference(np.array([0.1, 0.5, 0.9]), np.zeros(3), np.zeros(3))
    meas = Measurements(0.0, np.array([0.101, 0.501, 0.901]), np.zeros(3), M0.head_pressures, M0.rod_pressures)
    norms = {}
    for lam in (0.0, 0.5):
        c = make_controller("absmc", NOM, 1e-2, preset="paper", gamma_w1=50.0, lambda_w1=lam, gamma_m1=0.0,
                            gamma_s1=0.0, gamma_w2=0.0, gamma_m2=0.0, gamma_s2=0.0, kappa1=0.0, kappa2=0.0)
        history = []
        for k in range(400):
            c.step(0.01 * k, ref, meas)
            history.append(np.linalg.norm(c.w1))
        norms[lam] = np.array(history)
    assert norms[0.0][-1] > 1.9 * norms[0.0][199]            # grows linearly without the leakage
    assert abs(norms[0.5][-1] - norms[0.5][-50]) < 1e-3 * norms[0.5][-1]   # settles with it
    assert norms[0.5][-1] < 0.3 * norms[0.0][-1]


def _ramp_through_zero(c, start, accel, steps, offset=1e-3, dt=1e-2):
    """Step ``c`` along a reference whose velocity ramps from ``start`` at ``accel``, measured ``offset`` rad
    (a number, or one per step) off it; returns per step (tanh(qd_d / band), the integral's share, whether b's
    window sums it (a step at rest adds nothing), joint 1's command)."""
    from hydromj.controllers import bsmc as B
    from hydromj.controllers.absmc import STATE

    band, window, swing_min = (np.asarray(c.params[k], float)[0] for k in ("direction_band", "direction_window",
                                                                            "direction_swing_min"))
    rows, position = [], 0.0
    for k in range(steps):
        velocity = start + accel * k * dt
        position += velocity * dt
        ref = Reference(np.array([position, 0.5, 0.9]), np.array([velocity, 0.0, 0.0]), np.array([accel, 0.0, 0.0]))
        meas = Measurements(k * dt, ref.position + np.broadcast_to(offset, (steps,))[k], ref.velocity,
                            M0.head_pressures, M0.rod_pressures)
        command = c.step(k * dt, ref, meas)
        swing, before = STATE.view(c._s, "swing")[0], STATE.view(c._s, "swing_before")[0]
        summed = 0.0 < abs(velocity) < window and (swing >= swing_min or before >= swing_min)
        rows.append((np.tanh(velocity / band), B.WORK.view(c._w, "integral_command")[0], summed, command[0]))
    return np.array(rows)


def test_the_direction_offset_takes_the_step_measured_across_a_reversal():
    """Joint 1's direction offset against direction_offset_update by hand: held through the reversal's window,
    then moved once by gamma times the mean of tanh(qd_d / band) times the integral's share over the window's
    steps; a window left without a reversal, or a reversal after a swing shorter than direction_swing_min (a
    chirp's), moves nothing."""
    from hydromj.controllers.absmc import direction_offset_update

    c = make_controller("absmc", NOM, 1e-2, gamma_direction=0.8, direction_max=np.inf)  # (the share is volts here)
    rows = _ramp_through_zero(c, -0.1, 0.08, 200)  # 1.25 s one way, then the reversal; the window is 1.25 s wide
    velocity = -0.1 + 0.08 * np.arange(200) * 1e-2
    assert rows[:, 2].sum() > 100 and velocity[-1] > 0.05     # summed over the window, then left it
    expected = direction_offset_update(0.0, rows[rows[:, 2] == 1, 0], rows[rows[:, 2] == 1, 1], 0.8)
    assert abs(expected) > 1e-4                       # a step to take (the integral's share moved)
    np.testing.assert_allclose(c.direction_offset[0], expected, rtol=1e-12)
    np.testing.assert_array_equal(c.direction_offset[1:], 0.0)   # joints 2-3 held still / no direction offset

    held = make_controller("absmc", NOM, 1e-2)        # into the window and out again the same way: no reversal
    _ramp_through_zero(held, -0.2, 0.3, 60)
    _ramp_through_zero(held, -0.04, -0.3, 40)
    assert held.direction_offset[0] == 0.0
    short = make_controller("absmc", NOM, 1e-2)       # a 0.3 s swing into the reversal: not learnt
    rows = _ramp_through_zero(short, -0.03, 0.1, 100)     # crosses at 0.3 s, leaves the window at 0.8 s
    assert short.direction_offset[0] == 0.0 and not rows[:, 2].any()


def test_the_direction_offset_learns_from_whole_windows_only_and_within_its_bound():
    """A window of which one step failed the networks' error gate (|e| above learn_error_max) moves nothing: the
    mean over the rest of a window is the share's level, not its step (after a stretch at the valve limit, cut
    windows took b to 3 V; test_sampled_data's 10 V limit). Whatever a whole window measures, |b| stays within
    direction_max."""
    c = make_controller("absmc", NOM, 1e-2, direction_max=np.inf)
    base = _ramp_through_zero(c, -0.1, 0.08, 200)
    assert c.direction_offset[0] != 0.0                       # the whole window moves b
    gate = float(np.asarray(c.params["learn_error_max"])[0])
    velocity = -0.1 + 0.08 * np.arange(200) * 1e-2
    offsets = np.full(200, 1e-3)
    offsets[np.flatnonzero(np.abs(velocity) < 0.05)[-5:]] = 2.0 * gate   # the window's last five steps
    cut = make_controller("absmc", NOM, 1e-2, direction_max=np.inf)
    _ramp_through_zero(cut, -0.1, 0.08, 200, offset=offsets)
    assert cut.direction_offset[0] == 0.0
    bound = 0.2 * abs(c.direction_offset[0])
    capped = make_controller("absmc", NOM, 1e-2, direction_max=bound)
    rows = _ramp_through_zero(capped, -0.1, 0.08, 200)
    np.testing.assert_array_equal(rows[:, 2], base[:, 2])
    assert capped.direction_offset[0] == np.copysign(bound, c.direction_offset[0])


def test_a_step_at_the_valve_limit_voids_the_window():
    """One step of the window at the command limit (conditional integration holds the integral there) voids
    the window as a step outside the error gate does; the error stays inside the gate throughout."""
    c = make_controller("absmc", NOM, 1e-2, direction_max=np.inf)
    rows = _ramp_through_zero(c, -0.1, 0.08, 200)
    window = rows[:, 2] == 1
    limit = 0.999 * np.abs(rows[window, 3]).max()
    limited = make_controller("absmc", NOM, 1e-2, direction_max=np.inf, u_max=limit)
    rows = _ramp_through_zero(limited, -0.1, 0.08, 200)
    assert c.direction_offset[0] != 0.0 and (np.abs(rows[rows[:, 2] == 1, 3]) >= limit).any()
    assert limited.direction_offset[0] == 0.0


def _point_to_point(c, waypoints, offset):
    """Step ``c`` along minimum-jerk moves of joint 1 through ``waypoints`` (rad) with 1 s dwells (qd_d = 0
    there), measured ``offset`` rad off; returns b after each step, and per step (tanh(qd_d / band), the
    integral's share, whether the joint moves inside b's window)."""
    from hydromj.controllers import bsmc as B
    from hydromj.scenarios.references import PointToPoint

    band, window = (float(np.asarray(c.params[k], float)[0]) for k in ("direction_band", "direction_window"))
    ref = PointToPoint(tuple((q, 0.5, 0.9) for q in waypoints), (1.0,) * (len(waypoints) - 1), 1.0)
    offsets, rows = [], []
    for k in range(int(ref.total_time / 1e-2)):
        r = ref(k * 1e-2)
        c.step(k * 1e-2, r, Measurements(k * 1e-2, r.position + np.array([offset, 0.0, 0.0]), r.velocity,
                                         M0.head_pressures, M0.rod_pressures))
        offsets.append(c.direction_offset[0])
        v = r.velocity[0]
        rows.append((np.tanh(v / band), B.WORK.view(c._w, "integral_command")[0], 0.0 < abs(v) < window,
                     abs(v) < window))
    return np.array(offsets), np.array(rows)


@pytest.mark.parametrize("way", [1.0, -1.0])
def test_a_stop_between_two_moves_the_same_way_is_no_reversal(way):
    """At rest (qd_d = 0) the reference keeps the way it last moved: two moves the same way with a dwell
    between learn nothing, up as down (a stop had read as a positive motion, so a move down, a stop and a move
    down took the integral's level as a step, to b's bound); a move back through a dwell is a reversal."""
    same = make_controller("absmc", NOM, 1e-2)
    np.testing.assert_array_equal(_point_to_point(same, (0.0, 0.05 * way, 0.1 * way), -1e-3 * way)[0], 0.0)
    back = make_controller("absmc", NOM, 1e-2)
    b = _point_to_point(back, (0.0, 0.05 * way, 0.0), -1e-3 * way)[0]
    assert np.count_nonzero(np.diff(b)) == 1 and b[-1] != 0.0      # moved once, at the one reversal


def test_a_dwell_does_not_thin_the_step_measured_across_a_reversal():
    """Through a dwell (qd_d = 0) b takes the mean over the window's moving steps alone: the dwell's steps add
    nothing to the sum (tanh 0 = 0), and counted in its time they had thinned the step to the moving part's share
    of the window (a third here), so gamma = 1 was not the whole measured step."""
    from hydromj.controllers.absmc import direction_offset_update

    c = make_controller("absmc", NOM, 1e-2, direction_max=np.inf)
    b, rows = _point_to_point(c, (0.0, 0.05, 0.0), -1e-3)
    (updated,) = np.flatnonzero(np.diff(b)) + 1  # the step that left the reversal's window
    start = updated - 1
    while rows[start - 1, 3]:
        start -= 1
    window = np.arange(start, updated)
    moving = window[rows[window, 2] == 1]
    assert 0.2 < len(moving) / len(window) < 0.4      # the dwell is most of the window
    expected = direction_offset_update(0.0, rows[moving, 0], rows[moving, 1], 1.0)
    np.testing.assert_allclose(b[-1], expected, rtol=1e-9)


def test_the_direction_offset_leaves_a_chirps_reversals_alone():
    """The benchmark's chirp reverses joints 1-2 up to 40 times a second: there the error is the loop's dynamic
    lag, not the friction's leak step. With the swing gate (reversals of swings >= 0.5 s only) b stays within
    hundredths of a volt and the command is BSMC's; without it (and without b's bound) b learns tens of volts,
    the command's steps grow past BSMC's and the peak error by over a third (b 62 V, 2.3 deg against 0.14)."""
    cfg = CFG.replace(**{"sim.ctrl_dt": 1e-2})
    nom, scenario = NominalModel.from_config(cfg), get_scenario("chirp")
    out = {}
    for key, name, gains in (("bsmc", "bsmc", {}), ("absmc", "absmc", {}),
                             ("ungated", "absmc", {"direction_swing_min": 0.0, "direction_max": np.inf})):
        r = simulate(make_controller(name, nom, 1e-2, **gains), scenario, cfg, duration=scenario.duration)
        assert r.status == "ok", r.message
        m = r.metrics()
        out[key] = (np.asarray(m["command_increment_rms_V"][:2]), np.asarray(m["command_reversal_fraction"][:2]),
                    np.asarray(m["max_error_after_1s_deg"][:2]),
                    np.abs(r.signals["direction_offset"][:, :2]).max() if name == "absmc" else 0.0)
    assert out["absmc"][3] < 0.05 and np.all(out["absmc"][0] <= 1.01 * out["bsmc"][0]), out
    assert np.all(out["absmc"][1] <= out["bsmc"][1] + 1e-3), out
    assert out["ungated"][3] > 1.0 and np.all(out["ungated"][0] > 1.5 * out["bsmc"][0]), out
    assert np.all(out["ungated"][2] > 1.33 * out["bsmc"][2]), out


def test_the_constant_node_learns_a_valve_null_offset_through_the_plant():
    """The 10 ms form's torque-loop networks have a constant node (joints 1-2): driven by a plant whose valves
    open 0.1 V at zero command, it moves towards cancelling that offset (D2hat enters the command with -) and
    takes joints 1-2's error below the Gaussians' alone; on a plant without the offset it stays small and changes
    little. Joint 3 has none."""
    def run(offset, constant):
        cfg = PlantConfig().replace(**{"hydraulics.valve_null_offset": offset})
        ctrl = make_controller("absmc", NominalModel.from_config(cfg), cfg.sim.ctrl_dt, gamma_constant2=constant)
        return simulate(ctrl, get_scenario("exp"), cfg, payload_schedule=[(0.0, 20.0)])

    with_node, without = run(0.1, (0.5, 0.5, 0.0)), run(0.1, (0.0, 0.0, 0.0))
    assert with_node.meta["gains"]["gamma_constant2"] == [0.5, 0.5, 0.0]
    node = with_node.signals["d2_constant"]
    mid, end = node[len(node) // 2], node[-1]
    assert np.all(end[:2] > 0.03) and np.all(end[:2] < 0.1) and np.all(end[:2] > mid[:2]), (mid, end)
    assert end[2] == 0.0 and np.all(without.signals["d2_constant"] == 0.0)
    rms = np.array(with_node.metrics()["rms_error_after_1s_deg"])
    rms_without = np.array(without.metrics()["rms_error_after_1s_deg"])
    assert np.all(rms[:2] < 0.95 * rms_without[:2]), (rms, rms_without)
    clean = run(0.0, (0.5, 0.5, 0.0))
    assert np.all(np.abs(clean.signals["d2_constant"][-1]) < 0.03)
    assert clean.meta["preset"] == "tuned-10ms" and with_node.meta["gains"]["gamma_constant2"] == \
        list(ABSMC.PRESETS["tuned-10ms"]["gamma_constant2"])  # the preset's own value
