"""The record a likelihood reads and the interface every likelihood kind has.

A likelihood kind is built once from a :class:`SpectralRecord` (and, for a
weighted one, from the weights) and never changed afterwards.  Every kind
has the same two methods, vectorised over walkers:

* ``log_likelihood(theta, log_gain)`` -> ``(W,)``, ``-inf`` where not finite;
* ``expected_parts(theta, log_gain)`` -> ``(lambda, force_part)``, each ``(W, M)``:
  the expected tapered periodogram at the analysis bins and its oscillator x
  force part (``lambda`` minus the tracking noise's).

``theta`` is ``(W, D)`` in the sampled coordinates
``[ln omega0, ln gamma, ln sigma_noise, ln G_0 .. ln G_{K-1}, extra...]``
(rad/s, 1/s, signal units, ``G`` in (signal/s²)²/Hz); the likelihood reads the
first ``3 + K``.  ``log_gain(theta, omega=None)`` returns a phenomenon's
``(ln gain on G_u at omega, ln gain at Nyquist)``, each ``(W, F)`` and ``(W,)``,
or ``(None, None)``; ``omega=None`` means the record's analysis bins.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...spectral import analysis_bins
from ..spectrum import interpolation_matrix, knot_frequencies
from .periodogram import tapered_power


@dataclass(frozen=True)
class SpectralRecord:
    """One evenly sampled record as the likelihood sees it.

    Attributes
    ----------
    omega, freq : ndarray, shape (M,)
        The analysis bins (rad/s and Hz), DFT indices ``1 .. floor(N/2) - 1``.
    power : ndarray, shape (M,)
        The observed tapered periodogram (signal²).
    knots_hz : ndarray, shape (K,)
        The force spectrum's knots (Hz).
    B : ndarray, shape (M, K)
        Interpolation of ``ln G`` from the knots to the bins.
    dt : float
        Sampling period (s).
    n : int
        Number of samples.
    """

    omega: np.ndarray
    freq: np.ndarray
    power: np.ndarray
    knots_hz: np.ndarray
    B: np.ndarray
    dt: float
    n: int

    @classmethod
    def from_signal(cls, y, dt: float, n_knots: int, min_spacing_octaves: float, band_hz=None,
                    bins=None) -> "SpectralRecord":
        """The record of the signal ``y`` with ``n_knots`` knots (see :func:`~vida_bayes.fit.spectrum.knot_frequencies`);
        ``bins``: its :func:`~vida_bayes.spectral.analysis_bins`, if already computed."""
        y = np.asarray(y, dtype=float)
        bins = analysis_bins(y, dt) if bins is None else bins
        knots_hz = knot_frequencies(len(y), dt, n_knots, min_spacing_octaves, band_hz)
        return cls(omega=bins.omega, freq=bins.freq, power=tapered_power(y), knots_hz=knots_hz,
                   B=interpolation_matrix(knots_hz, bins.freq), dt=float(dt), n=len(y))

    @property
    def n_knots(self) -> int:
        return len(self.knots_hz)


def no_gain(theta, omega=None):
    """The ``log_gain`` of a model without a phenomenon's transfer: ``(None, None)``."""
    return None, None


class WhittleLikelihood:
    """The interface of a likelihood kind (see the module); subclasses implement both methods."""

    #: the text ``summary.json`` records as ``sampler.likelihood``
    name = "whittle"
    #: the Whittle terms' weights, one per bin, or ``None`` (all 1)
    weights = None

    def __init__(self, record: SpectralRecord):
        self.record = record
        self.power = record.power

    def log_likelihood(self, theta, log_gain=no_gain) -> np.ndarray:
        raise NotImplementedError

    def expected_parts(self, theta, log_gain=no_gain):
        raise NotImplementedError

    def expected(self, theta, log_gain=no_gain) -> np.ndarray:
        """The expected periodogram alone, ``(W, M)``."""
        return self.expected_parts(theta, log_gain)[0]
