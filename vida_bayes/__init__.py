"""vida_bayes: Video Input Driven Animation, made Bayesian.

Pipeline (one subpackage per stage, one function each)::

    track (track_video) -> fit (fit_tracks) -> phenomena -> synthesis (synthesize)
    -> report (make_report); simulate (simulate_card) and calibration (run_calibration)
    check the fit against the time-domain simulator (``vida_bayes.integrator``).

The public functions are re-exported here lazily so that ``import vida_bayes``
stays cheap (OpenCV and matplotlib are imported only where used).
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it.  The stage functions are named apart from their
# subpackages (``track_video`` in ``vida_bayes.track``, ``fit_tracks`` in ``vida_bayes.fit``...), so
# ``vida_bayes.fit`` is always the subpackage and ``vida_bayes.fit_tracks`` always the function.
_EXPORTS = {
    "VidaInputError": "vida_bayes._errors",
    "transfer_function": "vida_bayes.oscillator",
    "rho2": "vida_bayes.oscillator",
    "phase": "vida_bayes.oscillator",
    "beam_shape": "vida_bayes.oscillator",
    "c_shape": "vida_bayes.oscillator",
    "dft": "vida_bayes.spectral",
    "simulate_oscillator": "vida_bayes.integrator",
    "load_card": "vida_bayes.cards",
    "read_signal": "vida_bayes.tracks_io",
    "track_video": "vida_bayes.track",
    "simulate_card": "vida_bayes.simulate",
    "paper_estimate": "vida_bayes.fit.paper",
    "whittle_loglike": "vida_bayes.fit.likelihood",
    "fit_tracks": "vida_bayes.fit",
    "force_draws": "vida_bayes.fit.force",
    "make_report": "vida_bayes.report",
    "synthesize": "vida_bayes.synthesis",
    "run_calibration": "vida_bayes.calibration",
    "run_demo": "vida_bayes.demo",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        module = importlib.import_module(_EXPORTS[name])
        return getattr(module, name)
    raise AttributeError(f"module 'vida_bayes' has no attribute {name!r}")


def __dir__():
    return __all__
