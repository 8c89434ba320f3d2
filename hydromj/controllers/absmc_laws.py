"""ABSMC's laws in numpy form, for whole stacks of networks: the readable reference of :mod:`.absmc`'s kernel.

The kernel (:func:`hydromj.controllers.absmc.absmc_step`) runs these laws element by element over flat arrays;
``tests/test_absmc.py`` holds it to them from random states and gains. Eqs 25-28 (the Gaussian layer), 36-38
(the Taylor-Jacobian laws with sigma-modification), 42 (the switching robust gains) and the direction offset's
update at a reversal (not in the paper; docs/paper-notes.md).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rbf_forward", "rbf_rates", "switching_gain_rate", "direction_offset_update"]


def rbf_forward(inputs, centres, widths, weights):
    """Gaussian layer and outputs of a stack of networks.

    inputs (R, m), centres and widths (R, n, m), weights (R, n), one row per network.
    Returns mu (R, n), r = (inputs - centres)/widths (R, n, m), output (R,).
    """
    r = (inputs[:, None, :] - centres) / widths
    mu = np.exp(-np.sum(r * r, axis=2))
    return mu, r, np.sum(weights * mu, axis=1)


def rbf_rates(mu, r, widths, weights, centres, s_signed, gains):
    """Right-hand sides of (36)-(38) for every row: (dW, dm, dsigma).

    ``s_signed`` (R,) is the row's sliding variable times its sign (-1 in the
    position loop, +1 in the torque loop). ``gains`` = (gw, lw, gm, lm, gs, ls)
    broadcast against (R, 1) for the weights and (R, 1, 1) for centres and widths.
    dmu/dm = 2 mu (E-m)/sigma^2 = 2 mu r/sigma; dmu/dsigma = 2 mu (E-m)^2/sigma^3 = (dmu/dm) r.
    """
    gw, lw, gm, lm, gs, ls = gains
    smu = s_signed[:, None] * mu                        # sgn s_j mu_jk
    d_w = gw * (smu - lw * weights)
    g_m = (2.0 * weights * smu)[:, :, None] * r / widths    # sgn s_j W_jk dmu_jk/dm_jkd
    d_m = gm * (g_m - lm * centres)
    d_s = gs * (g_m * r - ls * widths)                  # sgn s_j W_jk dmu_jk/dsigma_jkd
    return d_w, d_m, d_s


def switching_gain_rate(eta, s_abs, eps, eps0, rate, loops=False):
    """Eq 42 per joint: grow at rate*|s| outside eps, shrink inside [eps0, eps], hold below eps0.

    ``loops``: the regions are each loop's (rows of 3 joints): the loop is outside when any joint's |s| > eps,
    inside [eps0, eps] when every joint is inside eps and one is at or above eps0; each joint's rate is its own.
    """
    grow = s_abs > eps
    shrink = (s_abs >= eps0) & (s_abs <= eps)
    if loops:
        shape = np.shape(s_abs)
        out = np.any(np.reshape(grow, (-1, 3)), axis=1, keepdims=True)
        band = ~out & np.any(np.reshape(s_abs >= eps0, (-1, 3)), axis=1, keepdims=True)
        grow = np.broadcast_to(out, (len(out), 3)).reshape(shape)
        shrink = np.broadcast_to(band, (len(band), 3)).reshape(shape)
    shrink = shrink & (eta > 0.0)   # the caller clamps to [eta_min >= 0, eta_max]
    return np.where(grow, rate * s_abs, np.where(shrink, -rate * s_abs, 0.0))


def direction_offset_update(offset, direction, integral_share, gain, bound=np.inf):
    """The direction offset after a reversal: b - gain * mean(tanh(qd_d / band) * share) over the reversal's
    window, projected onto [-bound, bound]. Over a window symmetric about the sign change the mean is half the
    share's step across the reversal, what b must add (b tanh steps by 2 b; D2hat enters the command with -), and
    the share's smooth part cancels."""
    step = np.asarray(gain) * np.mean(np.asarray(direction) * np.asarray(integral_share), axis=0)
    return np.clip(np.asarray(offset) - step, -np.asarray(bound), np.asarray(bound))
