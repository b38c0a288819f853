"""Posterior draws of the force time series (the Wiener conditional of DESIGN.md).

Given one posterior draw of the parameters, the DFT coefficients of the
force, ``U(nu)``, have a closed-form Gaussian conditional on the data
(paper-convention DFT, bins ``nu = 1 .. floor(N/2)-1``)::

    E[U | Y]   = G_u H* Y / (|H|² G_u + G_e)
    Var[U | Y] = G_u G_e / (|H|² G_u + G_e) / (2 N T)

with ``G_e = G_n + (aliased oscillator power)``, the part of the observed
spectrum the force at that bin cannot explain.  Drawing the coefficients and
inverting the DFT gives force series ``u(t)`` (signal/s²) that are exact
posterior draws; the mean force ``ū`` fills the DC bin and the Nyquist bin is
left at zero.  Bins where the noise dominates fall back to the prior on their
own, instead of the paper's hard band cut.
"""
from __future__ import annotations

import numpy as np

from ..oscillator import transfer_function
from .likelihood import _h2


def wiener_terms(model, theta):
    """Per-draw ``(G_u, H, G_e)`` at the analysis bins, each (S, M)."""
    theta = np.atleast_2d(theta)
    p = model.unpack(theta)
    omega, dt = model.omega, model.dt
    log_g = p["log_psd_knots"] @ model.B.T
    log_nyq = p["log_psd_knots"][:, -1]
    gain, gain_nyq = model.log_gain(theta)
    if gain is not None:
        log_g, log_nyq = log_g + gain, log_nyq + gain_nyq
    g_u = np.exp(log_g)
    H = transfer_function(omega[None, :], p["omega0"][:, None], p["gamma"][:, None])
    ws = 2 * np.pi / dt
    o2, g2 = (p["omega0"] ** 2)[:, None], (p["gamma"] ** 2)[:, None]
    alias = (_h2((omega - ws) ** 2, o2, g2) + _h2((omega + ws) ** 2, o2, g2)) * np.exp(log_nyq)[:, None]
    g_e = 2 * dt * p["sigma_noise"][:, None] ** 2 + alias
    return g_u, H, g_e


def force_draws(model, theta, force_mean=None, rng=None, mean_only: bool = False) -> np.ndarray:
    """Draws of the force per unit mass ``u(t)`` at the sample times.

    Parameters
    ----------
    model : OscillatorModel
    theta : ndarray, shape (S, D)
        Posterior draws of the sampled parameters.
    force_mean : ndarray, shape (S,), optional
        Mean force ``ū`` per draw (signal/s²); zero if omitted.
    rng : Generator or int, optional
    mean_only : bool
        Return the conditional means instead of draws.

    Returns
    -------
    ndarray, shape (S, N)
    """
    theta = np.atleast_2d(theta)
    g_u, H, g_e = wiener_terms(model, theta)
    u = wiener_draws(model, g_u, H, g_e, rng=rng, mean_only=mean_only)
    if force_mean is not None:
        u = u + np.asarray(force_mean, dtype=float)[:, None]
    return u


def wiener_draws(model, g_latent, transfer, g_e, rng=None, mean_only: bool = False) -> np.ndarray:
    """Draws of a latent series ``z(t)`` with PSD ``g_latent`` seen through ``transfer`` plus noise ``g_e``.

    The observed DFT is ``Y = transfer * Z + E``; each argument is (S, M)
    at the analysis bins.  Returns (S, N) series with zero mean.
    """
    rng = np.random.default_rng(rng)
    n, dt = model.n, model.dt
    Y = model.spectrum.Y[None, :]
    denom = np.abs(transfer) ** 2 * g_latent + g_e
    Z = g_latent * np.conj(transfer) * Y / denom
    if not mean_only:
        var = g_latent * g_e / denom / (2 * n * dt)
        z = rng.standard_normal((2,) + Z.shape)
        Z = Z + np.sqrt(var / 2) * (z[0] + 1j * z[1])
    half = np.zeros((Z.shape[0], n // 2 + 1), dtype=complex)
    half[:, model.spectrum.nu] = Z
    return np.fft.irfft(half * n, n=n, axis=1)


def snr_ratio(model, theta) -> np.ndarray:
    """The paper's Fig. 5 ratio per draw: force PSD over the PSD of the noise mapped into the force.

    ``(G_u) / (G_e / |H|²) = |H|² G_u / G_e``, shape (S, M).
    """
    g_u, H, g_e = wiener_terms(model, theta)
    return np.abs(H) ** 2 * g_u / g_e
