"""The VIDA paper's own estimator (§3.2–3.3): deterministic, the baseline.

1. DFT with the paper's convention (:mod:`vida_bayes.spectral`), bins
   ``nu = 1 .. floor(N/2)-1``.
2. ``omega0`` from the peak of ``|X(nu)|²``.
3. ``gamma`` as the half-power width ``Δω`` of ``|X|²`` around the peak (for
   small ``gamma`` the half-power width of ``|H|²`` equals ``gamma``); the
   crossings are interpolated linearly between bins.
4. Force per unit mass at each bin, ``f_i/m = x_i / (m rho(omega_i))``, with
   the phase ``theta`` removed: ``U = X / H(omega)``.
5. White-noise error analysis (Fig. 5): tracking noise ``sigma_noise`` from
   the top quarter of the band (where the oscillator's response has died
   away), its PSD mapped into the force, ``G_noise,u = G_n / |H|²``, the
   ratio of the force PSD to it, and the band where the (5-bin smoothed)
   ratio exceeds the threshold of 50, from the lowest bin up.
6. The force time series rebuilt from that band (Fig. 6).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..oscillator import transfer_function
from ..spectral import analysis_bins, inverse_dft

#: The paper's threshold on the signal-to-noise power-density ratio (§3.3).
SNR_THRESHOLD = 50.0


@dataclass
class PaperEstimate:
    """Result of the paper's estimator.

    Attributes
    ----------
    omega0, gamma : float
        Peak angular frequency (rad/s) and half-power width (1/s).
    zeta, f0 : float
        Derived damping ratio and natural frequency (Hz).
    sigma_noise : float
        White tracking-noise level estimated from the high-frequency bins.
    omega, power : ndarray
        Bin angular frequencies (rad/s) and ``|X(nu)|²``.
    force_psd, noise_psd, snr : ndarray
        One-sided PSD of the estimated force, the expected PSD of the noise in
        it (both (signal/s²)²/Hz), and their ratio.
    band_omega_max : float
        Upper edge of the band the force is rebuilt from (rad/s).
    band_mask : ndarray of bool
        Bins in that band.
    force : ndarray
        The rebuilt force per unit mass ``u(t)`` (signal/s²), mean excluded.
    half_power_edges : tuple of float
        The two interpolated half-power crossings (rad/s).
    """

    omega0: float
    gamma: float
    zeta: float
    f0: float
    sigma_noise: float
    omega: np.ndarray
    power: np.ndarray
    force_psd: np.ndarray
    noise_psd: np.ndarray
    snr: np.ndarray
    band_omega_max: float
    band_mask: np.ndarray
    force: np.ndarray
    half_power_edges: tuple

    def as_dict(self) -> dict:
        """Scalar results, with the names used in ``summary.json``."""
        return {
            "omega0": self.omega0,
            "gamma": self.gamma,
            "zeta": self.zeta,
            "f0": self.f0,
            "sigma_noise": self.sigma_noise,
            "half_power_edges": list(self.half_power_edges),
            "snr_threshold": SNR_THRESHOLD,
            "band_omega_max": self.band_omega_max,
            "band_over_omega0": self.band_omega_max / self.omega0,
        }


def _half_power_edges(omega, power, i_peak):
    half = power[i_peak] / 2.0
    lo = i_peak
    while lo > 0 and power[lo - 1] >= half:
        lo -= 1
    hi = i_peak
    while hi < len(power) - 1 and power[hi + 1] >= half:
        hi += 1
    # interpolate the crossings between the last bin above half and the first below
    if lo > 0:
        w_lo = omega[lo - 1] + (half - power[lo - 1]) / (power[lo] - power[lo - 1]) * (omega[lo] - omega[lo - 1])
    else:
        w_lo = omega[0]
    if hi < len(power) - 1:
        w_hi = omega[hi] + (power[hi] - half) / (power[hi] - power[hi + 1]) * (omega[hi + 1] - omega[hi])
    else:
        w_hi = omega[-1]
    return float(w_lo), float(w_hi)


def estimate_noise_sigma(power, n: int, frac: float = 0.25) -> float:
    """White-noise standard deviation from the top ``frac`` of the bins.

    For white noise ``E|X(nu)|² = sigma²/N``; the median of an exponential
    variable is ``ln 2`` times its mean, which makes this robust to the odd
    high-frequency line.
    """
    top = power[int(len(power) * (1 - frac)) :]
    return float(np.sqrt(n * np.median(top) / np.log(2.0)))


def paper_estimate(y, dt: float, threshold: float = SNR_THRESHOLD, smooth_bins: int = 5) -> PaperEstimate:
    """Run the paper's estimator on a signal ``y`` sampled every ``dt`` seconds.

    Parameters
    ----------
    y : array_like
        Displacement (or angle) samples, evenly spaced.
    dt : float
        Sampling period T (s).
    threshold : float
        Signal-to-noise power-density ratio above which the force estimate is
        trusted (the paper uses 50).
    smooth_bins : int
        Width of the running mean applied to the ratio before thresholding.
    """
    y = np.asarray(y, dtype=float)
    sp = analysis_bins(y, dt)
    omega, power, n = sp.omega, sp.power, sp.n
    i_peak = int(np.argmax(power))
    omega0 = float(omega[i_peak])
    w_lo, w_hi = _half_power_edges(omega, power, i_peak)
    gamma = max(w_hi - w_lo, 1e-12)

    H = transfer_function(omega, omega0, gamma)
    U = sp.Y / H  # f_i/m with the phase theta removed
    sigma = estimate_noise_sigma(power, n)
    force_psd = 2.0 * n * dt * np.abs(U) ** 2
    noise_psd = 2.0 * dt * sigma**2 / np.abs(H) ** 2
    snr = force_psd / noise_psd
    kernel = np.ones(smooth_bins) / smooth_bins
    snr_smooth = np.convolve(snr, kernel, mode="same")
    below = np.nonzero(snr_smooth < threshold)[0]
    # the band runs from the lowest bin up to the first drop below the threshold past the peak
    below_after_peak = below[below > i_peak]
    i_cut = int(below_after_peak[0]) if below_after_peak.size else len(omega)
    band = np.zeros(len(omega), dtype=bool)
    band[:i_cut] = True
    band &= snr_smooth >= threshold
    band_omega_max = float(omega[i_cut - 1]) if i_cut > 0 else 0.0

    U_half = np.zeros(n // 2 + 1, dtype=complex)
    U_half[sp.nu[band]] = U[band]
    force = inverse_dft(U_half, n)
    return PaperEstimate(
        omega0=omega0,
        gamma=float(gamma),
        zeta=float(gamma / (2 * omega0)),
        f0=float(omega0 / (2 * np.pi)),
        sigma_noise=sigma,
        omega=omega,
        power=power,
        force_psd=force_psd,
        noise_psd=noise_psd,
        snr=snr,
        band_omega_max=band_omega_max,
        band_mask=band,
        force=force,
        half_power_edges=(w_lo, w_hi),
    )
