"""Slow estimators behind the leak feed-forward: the tool's mass and the joint's Coulomb friction, from the
measured actuator force, and the leak's size relative to the nominal model's, from the flow balance.

Why (docs/paper-notes.md, "Joint 3's leak"): the leak feed-forward (:func:`.nominal.leak_command`)
supplies the internal leak of the force the actuator holds. The nominal model knows the arm without
its payload and without friction, and on joint 3 those are most of the force (at `exp` 20 N the
payload doubles the gravity force and Coulomb friction adds +-430 N, flipping at every reversal). The
measured force knows them, but a feed-forward of the measured force (or pressures) is positive pressure
feedback: it cancels the leak's damping of the oil column, and it diverged.

So the measured force enters through two slow, bounded parameters only. For actuator ``j``,

    F_j = A1 P1 - A2 P2 ~ F0_j(q, qd) + theta_m phi_m(q) + theta_c phi_c(q, qd)

with F0 the nominal model's force (C0 qd + G0 + M0 qdd_ref) / J at the measured state, phi_m = dG_j/dm / J_j
the gravity force per kilogram at the tool (the payload is a point mass at the tool, where the
nominal m3 sits), phi_c = sat(qd_j / band) / J_j the Coulomb force per N m of friction torque. The
residual r = F - F0 - theta . phi drives the normalized gradient (Goodwin and Sin's projection
algorithm, slowed down),

    theta += (dt / tau) Lambda phi r / (phi^T Lambda phi + floor),   Lambda = diag(m_max^2, c_max^2),

which moves the fitted force by at most dt/tau of its residual per step (a first-order lag of time
constant tau seconds along phi), projected onto theta_m in [m_min, m_max] and theta_c in [0, c_max].
The feed-forward then evaluates the same regressors at the *reference* (pose and velocity), so it
follows the trajectory without lag and turns the friction with the reference's reversal.

Closed loop: a pressure perturbation reaches the valve only through theta, i.e. through an integrator
of gain 1/tau (times the leak command's sensitivity to force, which is what the raw measured-force
feed-forward fed back at full gain). At the oil column's frequency (tens of Hz) that gain is
1/(tau omega) ~ 1e-3 of the raw feed-forward's, so the column keeps its leak damping (tests/
test_load_estimator.py drives the plant: a leak-free plant does not ring); and since on joint 3 the force is set
by the load, not by the command, the slow loop converges to the load whatever the leak.

The leak's size. The feed-forward is the nominal leak flow divided by the nominal valve gain, so a
nominal leakage coefficient x2 of the plant's asks twice the flow the plant drains, and on a leak-free
plant it asks flow that only moves the cylinder (the valve integral then carries all of it: 0.095 deg
and 0.061 deg at `exp` 20 N against 0.009 deg). The nominal model's flow balance over the last
period (eq 9 with eq 48's leak, in force units),

    y = F2(P, sign u) u_prev + F1 qd - (x3 - x3_prev) / dt  =  theta_L (kappa1 + kappa2) C_L (P1 - P2)

with the command u_prev held over the period and x3 = A1 P1 - A2 P2, is linear in the ratio theta_L of
the plant's leak to the nominal one (with a flow-gain error, of the plant's leak-to-flow-gain ratio to
the nominal one's, which is what the feed-forward needs). The same normalized gradient of time
constant tau_L, projected onto [0, theta_max], fits it; the feed-forward and the leak regime use
theta_L C_L. Where the leak drains the chambers within a period the measured y / phi is the plant's
ratio whatever the command (the feed-forward cannot feed itself); without a leak the period's flow
balance telescopes to zero over the run and theta_L goes to 0. The pressures enter only through this
slow ratio, as in the load estimator.
"""

from __future__ import annotations

import math

from .._jit import kernel
from .nominal import C_D1, C_D2, C_G, C_L2, C_L3
from ..physics.linkage import cylinder_jacobian


@kernel
def load_regressors(j, q2, q3, qd, c, band):
    """(phi_m, phi_c) for actuator ``j`` at pose (q2, q3) and joint velocity ``qd``: the actuator force
    per kilogram at the tool (gravity; N/kg) and per N m of Coulomb friction torque (1/m or 1)."""
    jac = 1.0 if j < 2 else cylinder_jacobian(q3, c[C_D1], c[C_D2])
    g = c[C_G]
    if j == 0:
        phi_m = 0.0  # joint 1's axis is vertical: the tool's weight exerts no torque about it
    elif j == 1:
        phi_m = -g * (c[C_L2] * math.sin(q2) + c[C_L3] * math.sin(q2 + q3))
    else:
        phi_m = -g * c[C_L3] * math.sin(q2 + q3)
    v = qd / band
    sat = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
    return phi_m / jac, sat / jac


@kernel
def load_update(theta_m, theta_c, phi_m, phi_c, residual, rate, m_min, m_max, c_max):
    """One step of the normalized gradient with projection: the new (theta_m, theta_c).

    ``rate`` is dt / tau (at most 1: the fitted force moves by that fraction of its residual).
    """
    lm, lc = m_max * m_max, c_max * c_max
    norm = lm * phi_m * phi_m + lc * phi_c * phi_c
    floor = 1e-9 * (lm + lc)  # at a pose where both regressors vanish nothing is learned
    step = rate * residual / (norm + floor)
    theta_m = theta_m + step * lm * phi_m
    theta_c = theta_c + step * lc * phi_c
    theta_m = m_min if theta_m < m_min else (m_max if theta_m > m_max else theta_m)
    theta_c = 0.0 if theta_c < 0.0 else (c_max if theta_c > c_max else theta_c)
    return theta_m, theta_c


@kernel
def leak_regime(kappa1, kappa2, a1, a2, leak, dt, onset):
    """How far the leak makes the actuator a force source at the control period, from the nominal model:
    0 below ``onset``, rising to 1 as the leak drains the chambers many times within a period.

    The index n = dt / tau_leak, with tau_leak = 1 / (leak (kappa1/A1 + kappa2/A2)) the time the cross-port
    leak takes to equalise the chambers (beta/V = kappa/A). Returns max(0, 1 - onset/n).
    Where n is large the valve's command sets a force (the chambers' pressures follow the flow balance
    within the period), not a velocity: the valve's flow feed-forward is then a damper of conductance A^2/leak,
    and the valve integral's force gain grows as 1/leak while that damping's square shrinks as 1/leak^2
    (the third-order loop m s^3 + b s^2 + b lam1 s + Ki loses its Routh margin b^2 lam1 > m Ki).
    """
    n = dt * leak * (kappa1 / a1 + kappa2 / a2)
    if n <= onset or n <= 0.0:
        return 0.0
    return 1.0 - onset / n


@kernel
def leak_scale_update(theta, flow_balance, nominal_leak_rate, rate, theta_max, floor):
    """One step of the leak-size estimator: theta_L fitted to ``flow_balance`` = theta_L ``nominal_leak_rate``
    (both in N/s for the actuator force) by the normalized gradient of gain ``rate`` = dt / tau_L (at most 1),
    projected onto [0, theta_max]; ``floor`` (N/s) keeps a step small where the nominal leak is."""
    phi = nominal_leak_rate
    theta = theta + rate * phi * (flow_balance - theta * phi) / (phi * phi + floor * floor)
    return 0.0 if theta < 0.0 else (theta_max if theta > theta_max else theta)
