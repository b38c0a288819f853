"""Which likelihood a card gets: the one place that reads ``[likelihood] kind`` and ``bin_weights``.

* ``kind = "tapered_whittle"``: :class:`~.tapered.TaperedWhittle`.
* ``kind = "debiased_whittle"``: :class:`~.debiased.DebiasedWhittle`.
* ``kind = "auto"``: tapered, or debiased once the fit's mode shows a resonance
  narrow for the record (``narrow``; see :data:`vida_bayes.fit.run.AUTO_DEBIAS_DECAYS`).
* ``bin_weights = "correlation"``: :class:`~.weighted.CorrelationWeighted` on the
  debiased kind, once the bins' correlation at the mode (``corr``) is known.

The fit asks again, with ``narrow`` or ``corr``, after it has found a mode;
each call builds a new, complete object.
"""
from __future__ import annotations

from .base import SpectralRecord, WhittleLikelihood
from .debiased import DebiasedWhittle
from .tapered import TaperedWhittle
from .weighted import CorrelationWeighted

#: ``[likelihood] kind`` -> the class (``auto`` starts as the tapered one)
KINDS = {"tapered_whittle": TaperedWhittle, "debiased_whittle": DebiasedWhittle, "auto": TaperedWhittle}


def make_likelihood(kind: str, record: SpectralRecord, narrow: bool = False, corr=None) -> WhittleLikelihood:
    """The likelihood for ``[likelihood] kind`` on ``record``.

    Parameters
    ----------
    kind : {"tapered_whittle", "debiased_whittle", "auto"}
    record : SpectralRecord
    narrow : bool
        The resonance is narrow for the record: ``auto`` gives the debiased kind.
    corr : ndarray, shape (M, M), optional
        The bins' periodogram correlation at the mode: the debiased kind weighted by it
        (``bin_weights = "correlation"``, which implies the debiased likelihood).
    """
    if corr is not None:
        return CorrelationWeighted(DebiasedWhittle(record), corr)
    if kind == "auto" and narrow:
        return DebiasedWhittle(record)
    return KINDS[kind](record)


def debiased_kind(likelihood: WhittleLikelihood) -> DebiasedWhittle:
    """The debiased kind inside ``likelihood`` (itself, or a weighted one's base), else a new one on its record.

    The bins' correlation and the sandwich's Jacobian come from the exact expected periodogram whatever
    kind the fit samples with.
    """
    base = likelihood.base if isinstance(likelihood, CorrelationWeighted) else likelihood
    return base if isinstance(base, DebiasedWhittle) else DebiasedWhittle(likelihood.record)
