"""The Whittle likelihood of a tracked signal: one interface, one module per kind.

* :mod:`.periodogram` — the taper, the observed periodogram, the plain ``lambda`` and Whittle sum.
* :mod:`.base` — :class:`SpectralRecord` (what a likelihood reads) and the interface.
* :mod:`.tapered` — :class:`TaperedWhittle`, the default kind.
* :mod:`.debiased` — :class:`DebiasedWhittle`, the exact expected tapered periodogram.
* :mod:`.weighted` — :class:`CorrelationWeighted`, the bins' correlation weighting on a kind.
* :mod:`.factory` — :func:`make_likelihood`, the card's choice.
"""
from .base import SpectralRecord, WhittleLikelihood, no_gain
from .debiased import DebiasedWhittle
from .factory import debiased_kind, make_likelihood
from .periodogram import TAPER_FRACTION, model_spectrum, taper, tapered_power, tukey_window, whittle_loglike
from .tapered import TaperedWhittle
from .weighted import CorrelationWeighted, bin_correlation, bin_correlation_weights, correlation_at

__all__ = [
    "SpectralRecord", "WhittleLikelihood", "no_gain", "TaperedWhittle", "DebiasedWhittle", "CorrelationWeighted",
    "make_likelihood", "debiased_kind", "bin_correlation", "bin_correlation_weights", "correlation_at", "TAPER_FRACTION",
    "model_spectrum", "taper", "tapered_power", "tukey_window", "whittle_loglike",
]
