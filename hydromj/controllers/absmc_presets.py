"""ABSMC's presets: Table 2's gains (the paper's form) and the sampled-data form's, with the reasons for each value.

Kept apart from :mod:`.absmc` (the laws and their kernel), which reads them. Every key is a gain of
:data:`hydromj.controllers.absmc.GAINS` or a parameter its ``_gain_values`` derives one from; the
sampled-data keys are discussed in docs/paper-notes.md ("round 3") and docs/results.md.
"""

from __future__ import annotations

import numpy as np

#: Table 2, ABSMC (simulation column). Lambda11 "2, 2.10^-3" read as 2.2e-3 (decimal comma).
PAPER_ADAPT = {
    "gamma_w1": 2.0, "lambda_w1": 2.2e-3,
    "gamma_m1": 10.0, "lambda_m1": 1e-6,
    "gamma_s1": 1e-6, "lambda_s1": 1e-5,
    "eps1": (200e-4, 1e-4, 1e-4), "eps1_ratio": 1e-2,          # eps10 = 1e-2 eps1
    "gamma_eta1": 6e3, "kappa1": (40.0, 40.0, 28.0),
    "gamma_w2": 20e-4, "lambda_w2": 4.4e-3,
    "gamma_m2": 10.0, "lambda_m2": 1e-6,
    "gamma_s2": 1e-6, "lambda_s2": 1e-5,
    "eps2": (1.0, 1.0, 1.0), "eps2_ratio": 1e-2,
    "gamma_eta2": 6e3, "kappa2": (0.2, 0.2, 0.14),
    # not in the paper (docs/paper-notes.md "Eq 42 as printed diverges"): a projection of eta-hat onto
    # [eta, 2 eta] of BSMC's inherited gains (Remark 3). Table 2's eps1 (1e-4 rad/s on joints 2-3) lies
    # below what a tanh boundary layer can reach, so eq 42 only ever grows: unprojected, eta-hat reached
    # 1e5 (position loop) and 1e9 (torque loop) and the run diverged at 1.4 s.
    "eta1_min": 50.0, "eta2_min": 100.0, "eta1_max": 100.0, "eta2_max": 200.0,
    "scale1": (0.0175, 0.1, 1.0),          # e (rad), de (rad/s), s1 (rad/s) -> ~1
    "scale2": (20.0, 20.0, 500.0),         # e3 and s2 per joint (N m, N m, N)
    "centre_span": 1.0,                    # initial centres on the diagonal in [-span, span]
    "centre_grid2": 0.0,                   # per joint, the torque-loop network's initial centres: 0 the diagonal,
                                           # 1 STAGGERED_GRID
    "width0": 1.0,                         # initial widths (scaled units)
    "sigma_min": 0.1, "sigma_max": 10.0, "centre_max": 5.0,
    "weight_max1": np.inf, "weight_max2": np.inf,   # projection bounds on |W| (none in the paper)
    "state_inputs": 0, "learn_on_s1": 0, "learn_on_integral": 0.0, "input_offset": (0.0, 0.0, 0.0),
    "learn_error_max": np.inf,
    "learn_error_min": 0.0, "learn_after": 0.0, "learn_leak_rate_max": np.inf, "learn_speed_min": 0.0,
    "learn_accel_max": np.inf,
    "direction_band": 0.0, "gamma_direction": 0.0, "direction_window": 0.0, "direction_swing_min": 0.0,  # no
    "direction_max": np.inf,  # direction offset (not in the paper)
    # eq 42's case is the loop's (docs/paper-notes.md "Eq 42's regions are the loop's"): s_i is outside eps_i when
    # any joint's |s_ij| > eps_ij, inside [eps_i0, eps_i] when every joint is inside eps_i and one is at or above
    # eps_i0; the proof's cases (44)-(46) ("exists ||s_i|| >= eps_i", "for all ||s_i|| < eps_i") need exactly that.
    "eps_loop": 1,
    "gamma_constant2": 0.0,        # the torque-loop networks' constant node (not in the paper: none)
}

#: The sampled-data form (docs/paper-notes.md): on BSMC's sampled-data loops the paper's position
#: network (output into x3d) and both switching gains act only through the force loop, which is
#: open at 10 ms (K2 = 0), so the ablation finds them inert and they are off. The torque-loop network
#: does the work: it learns the valve offset the plant needs (leakage flow, flow-gain error, friction) as a
#: function of the reference state, from the integral action's share (joints 1-2) or s1 (joint 3), so the
#: integral no longer has to carry it.
SAMPLED_ADAPT = dict(
    PAPER_ADAPT,
    gamma_w1=0.0, gamma_m1=0.0, gamma_s1=0.0, kappa1=0.0, kappa2=0.0, eta2=0.0,
    state_inputs=1, learn_on_s1=1,
    eps_loop=0,                            # eq 42 per joint, as the ablation (docs/ablation.md) ran it
    input_offset=(0.0, 0.3, 0.8),          # the home pose (rad): the networks' input origin
    # q_d - q0 (rad), qd_d (rad/s), unused: the grid spans the workspace and both scenarios' speeds (sim's joint 1
    # reaches 0.66 rad/s: at 0.4 rad/s per unit it ran off the grid, where ABSMC's joint 1 was 1.25x BSMC's)
    scale2=(0.6, 0.8, 1.0),
    width0=0.5,
    # joints 1-2: the centres on a staggered grid of the input plane, not the diagonal: Gaussians of equal width
    # centred on the diagonal are symmetric in their two inputs, so they cannot hold an offset that depends on
    # qd_d alone (a flow-gain error: on exp joint 1's path, a circle in the scaled plane, f(x, y) = f(y, x)).
    # Joint 3 keeps the diagonal: on the grid its s1-learning made exp_large's joint 3 2.0x BSMC's (learning a
    # transient where the cylinder's flow gain is at its extreme; 0.98x on the diagonal)
    centre_grid2=(1.0, 1.0, 0.0),
    # joints 1-2 learn the integral action's share of the command (learning feed-forward): the integral
    # surface (lam_i) takes the offset first and leaves s1 at ~3e-3 rad/s, whose sigma-modification equilibrium
    # was ~0.06 V against the ~1.5 V a flow-gain error needs; the integral's share is the offset itself, smooth,
    # and the network that takes it over (slower than the integral) adds no fast integrator of s1 to the loop;
    # learning on s1 at the gain that offset needs rang in start-up transients (docs/paper-notes.md). Joint 3, whose
    # integral is on the valve command and whose flow gain varies tenfold along the stroke, learns on s1.
    learn_on_integral=(1.0, 1.0, 0.0),
    gamma_w2=(5.0, 5.0, 5.0), lambda_w2=(0.05, 0.01, 0.05), gamma_m2=0.0, gamma_s2=0.0,
    weight_max2=5.0,                       # V: a node never asks for more than 5 V of offset
    # joints 1-2: a constant node beside the Gaussians (an RBF network's bias, mu = 1), learnt by the weights' law: a
    # constant offset (a valve's null offset, the mean of a flow-gain error's) the Gaussians hold only as a sum with
    # ripple along the path, which the integral then chased. exp 20 N, null offset 0.1 V, ideal spool, pressure
    # noise: ABSMC's joint 1 0.726 -> 0.695x BSMC (three seeds 0.685-0.695); flow gain x0.8 0.39/0.64 -> 0.33/0.54x;
    # Coulomb x3 0.64/0.64 -> 0.65/0.65x. At 1 (and 5) it took over the Gaussians' share: Coulomb x3 0.67x (5: joint 1
    # 0.80x everywhere). Joint 3 (learning on s1) gained nothing from one (null offset 0.93 -> 0.92x)
    gamma_constant2=(0.5, 0.5, 0.0),
    # rad: learn from tracking, not from transients far off it: 0.5 deg on joint 3, 0.1 deg on joints 1-2 (which
    # hold <= 0.03 deg in every study cell; coming off the valve limit their integral's share is the lag, not an
    # offset: at 10 V on sim it had taught 1.06 V in a few samples)
    learn_error_max=(0.00175, 0.00175, 0.0087),
    # joint 3: not in the first 0.5 s (the start-up transient), nor while the leak-size estimator is still
    # settling (faster than 0.05/s: its transient, e.g. 1 -> 0 on a leak-free plant, is the estimator's, not
    # the plant's), nor from errors below 1e-5 rad, where the loop already holds it and learning on s1 only adds
    # the weights' noise; joints 1-2, which learn the integral's smooth share, always (docs/paper-notes.md)
    learn_after=(0.0, 0.0, 0.5), learn_leak_rate_max=(np.inf, np.inf, 0.05), learn_error_min=(0.0, 0.0, 1e-5),
    # joints 1-2 learn along the path, not on a held reference (|qd_d| < 2 mrad/s): a held pose's disturbance is
    # the integral's to hold, and the network learning it with the integral made a double integrator (a tool
    # force's recovery took 0.58 s with a 27 % overshoot, against BSMC's 0.21 s)
    learn_speed_min=(0.002, 0.002, 0.0),
    # joint 3 learns only while |qdd_d| <= 1 rad/s^2: where the reference outruns the loop its error is the loop's
    # dynamic lag (~|qdd_d| / w_c^2), a function of qdd_d and above that a network of (q_d, qd_d) learns as a
    # spurious offset (on the benchmark's chirp it learnt 2 V and reversed its command on 28.5 % of the steps). The
    # bound is the learning band times the loop's bandwidth squared: 0.0087 rad x (2 pi 1.7 Hz)^2 = 1.0 rad/s^2,
    # 1.7 Hz being BSMC's joint-3 -3 dB on that chirp. sim, exp and exp_large stay below it (0.83 rad/s^2 at most),
    # so the study cells do not change; joints 1-2 learn the integral's smooth share and need no such gate
    learn_accel_max=(np.inf, np.inf, 1.0),
    # joints 1-2: a valve offset b tanh(qd_d / 0.01 rad/s) of the direction of travel, b learnt at the reversals. The
    # friction torque flips at a reversal, the chambers' pressure difference with it, and so does the leak flow it
    # drives: the valve must step its offset by that flow (about 0.065 V on exp joint 1 at Coulomb x3), a step the
    # network of (q_d, qd_d) cannot resolve (docs/results.md). 0.01 rad/s is the band over which the friction
    # changes sign (Table 1's plant; on a rig, its stiction band). b learns from the integral's share, as the
    # network does, but only within 0.05 rad/s of a reversal, once per reversal (held while the window lasts, then
    # moved by the step the share made across it: continuously adapted, b moved the command inside the window and
    # the first reversal's peak error grew 27 %), and the network learns the rest: learning the same share
    # everywhere, b took up whatever of the smooth offset correlates with the direction (0.1 V of exp joint 2's).
    # Only reversals of a swing of 0.5 s or more (longer than the reversal's 0.3 s transient): a chirp's
    # reversals are its dynamic lag, and learning those (unbounded), b reached 62 V and the peak error 2.3 deg
    # (BSMC 0.14). gamma 1 takes the whole measured step (deadbeat on it); 1.5 does a little
    # better, 2.5 a little worse, bounded (docs/paper-notes.md)
    direction_band=(0.01, 0.01, 0.0), gamma_direction=(1.0, 1.0, 0.0), direction_window=(0.05, 0.05, 0.0),
    direction_swing_min=(0.5, 0.5, 0.0),
    # b's bound, a backstop: four times the largest b a study cell learns (0.11 V, joint 1 at ten times the
    # leakage; the oracle's at Coulomb x3 is 0.035 V). Only whole windows count: a window cut short by the valve
    # limit measured the share's level, not its step, and b took 3 V
    direction_max=(0.5, 0.5, 0.0),
    eps2=np.inf,
    eta1_min=0.0, eta2_min=0.0, eta1_max=np.inf, eta2_max=np.inf,   # as before the paper preset's projection
)
#: Section 4.2, the experiment's ABSMC gains: Table 2's but Gamma41 = Gamma42 = 5e3.
PAPER_EXP_ADAPT = dict(PAPER_ADAPT, gamma_eta1=5e3, gamma_eta2=5e3, eta1_min=5.0, eta1_max=10.0)
