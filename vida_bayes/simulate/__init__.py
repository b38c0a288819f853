"""``vida simulate``: a card's oscillator simulated in the time domain (the truth for tests and calibration).

* :func:`simulate_card` — a card's truth, or a draw from its prior, through the simulator.
* :func:`write_simulation` — ``tracks.csv``, ``truth.json`` and ``truth_force.csv`` of a simulation.
* :func:`truth_from_card`, :func:`truth_from_prior`, :func:`prior_model`,
  :func:`calibration_rest` — the pieces calibration uses to draw a truth and fit it.
* The simulator itself, :func:`~vida_bayes.integrator.simulate_oscillator`, is
  core (:mod:`vida_bayes.integrator`); it is re-exported here.
"""
from ..integrator import SimulatedRecord, red_psd, simulate_oscillator, white_psd
from ._card import (
    calibration_rest,
    prior_model,
    simulate_card,
    truth_from_card,
    truth_from_prior,
    write_simulation,
)

__all__ = [
    "SimulatedRecord",
    "calibration_rest",
    "prior_model",
    "red_psd",
    "simulate_card",
    "simulate_oscillator",
    "truth_from_card",
    "truth_from_prior",
    "white_psd",
    "write_simulation",
]
