"""Steps 2(a)–(b): the oscillator's parameters and the force behind the motion.

* :mod:`.paper` — the paper's deterministic estimator (the baseline).
* :mod:`.likelihood`, :mod:`.spectrum`, :mod:`.model` — the Whittle posterior.
* :mod:`.sampler` — the mode, emcee, convergence and stuck-walker checks.
* :mod:`.force` — exact posterior draws of the force (Wiener conditional).
* :mod:`.results`, :mod:`.api` — the fit folder and ``vida fit``.
"""
from .api import fit_tracks
from .force import force_draws
from .paper import paper_estimate
from .run import FitResult, fit_signal

__all__ = ["fit_tracks", "fit_signal", "force_draws", "paper_estimate", "FitResult"]
