"""The free force spectrum: ``ln G_u`` at K knots, piecewise linear in log-log.

Knots are log-spaced from the lowest DFT bin ``1/(N T)`` to the Nyquist
frequency ``1/(2T)`` (Hz).  Between knots ``ln G_u`` is linear in ``ln f``;
outside it is held at the end values.  Identifiability (paper
§3.2): the force has no salient feature near ``omega0``, so the knots must be
coarser than the resonance; :func:`knot_frequencies` refuses a spacing below
the card's ``min_spacing_octaves``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import VidaInputError


def knot_frequencies(n: int, dt: float, n_knots: int, min_spacing_octaves: float = 1.0 / 3.0, band_hz=None) -> np.ndarray:
    """Log-spaced knot frequencies (Hz) over ``[1/(N T), 1/(2 T)]``, or over ``band_hz`` clipped to it."""
    f_lo, f_hi = 1.0 / (n * dt), 0.5 / dt
    if band_hz is not None:
        f_lo, f_hi = max(f_lo, float(band_hz[0])), min(f_hi, float(band_hz[1]))
        if not f_hi > f_lo:
            raise VidaInputError(f"force_spectrum.band_hz {list(band_hz)} does not overlap this record's band [{1 / (n * dt):.3g}, {0.5 / dt:.3g}] Hz")
    spacing = np.log2(f_hi / f_lo) / (n_knots - 1)
    if spacing < min_spacing_octaves:
        k_max = int(np.floor(np.log2(f_hi / f_lo) / min_spacing_octaves)) + 1
        raise VidaInputError(
            f"force_spectrum.n_knots = {n_knots} puts knots {spacing:.2f} octaves apart on this record, "
            f"finer than min_spacing_octaves = {min_spacing_octaves:g}; use at most {k_max} knots or a longer record"
        )
    return np.exp(np.linspace(np.log(f_lo), np.log(f_hi), n_knots))


@dataclass(frozen=True)
class KnotSpectrum:
    """Linear map from knot values ``ln G_k`` to ``ln G_u`` at fixed frequencies.

    Parameters
    ----------
    knots_hz : ndarray, shape (K,)
        Knot frequencies (Hz), increasing.
    freq_hz : ndarray, shape (M,)
        Frequencies where the spectrum is evaluated (Hz).
    """

    knots_hz: np.ndarray
    freq_hz: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """Interpolation matrix ``B`` (M, K): ``ln G(freq) = B @ ln G_knots``."""
        return interpolation_matrix(self.knots_hz, self.freq_hz)

    @property
    def spacing_octaves(self) -> float:
        return float(np.log2(self.knots_hz[-1] / self.knots_hz[0]) / (len(self.knots_hz) - 1))


def interpolation_matrix(knots_hz, freq_hz) -> np.ndarray:
    """Weights of piecewise-linear interpolation in ``ln f`` (flat outside the knots)."""
    lk = np.log(np.asarray(knots_hz, dtype=float))
    lf = np.clip(np.log(np.asarray(freq_hz, dtype=float)), lk[0], lk[-1])
    j = np.clip(np.searchsorted(lk, lf, side="right") - 1, 0, len(lk) - 2)
    w = (lf - lk[j]) / (lk[j + 1] - lk[j])
    B = np.zeros((len(lf), len(lk)))
    rows = np.arange(len(lf))
    B[rows, j] = 1.0 - w
    B[rows, j + 1] += w
    return B


def knot_psd_function(knots_hz, log_g_knots):
    """A callable ``G(f)`` (one-sided PSD) from knot values, for the simulator."""
    knots_hz = np.asarray(knots_hz, dtype=float)
    log_g_knots = np.asarray(log_g_knots, dtype=float)

    def psd(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros_like(f)
        pos = f > 0
        out[pos] = np.exp(interpolation_matrix(knots_hz, f[pos]) @ log_g_knots)
        return out

    return psd
