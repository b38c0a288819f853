"""One simulation of simulation-based calibration (Talts et al. 2018), as a pure function.

For simulation ``i`` of a run with seed ``S``, every random choice comes from
``numpy.random.SeedSequence([S, i])`` (spawned into: the prior draw and the
simulator, the fit, the choice of rank draws), so the record does not depend
on which process or machine ran it, nor on how many ran beside it.

Steps: draw the sampled parameters from the card's prior
(:func:`~vida_bayes.simulate.truth_from_prior`), simulate with the
time-domain simulator (not the likelihood run backwards), fit with
:func:`~vida_bayes.fit.run.fit_signal` exactly as ``vida fit`` does, thin the
posterior to roughly independent draws (every ``ceil(tau_max / thin)``-th
stored draw per chain), and record for each parameter the rank of the truth
among ``L`` of those draws and whether each central interval covers it.
"""
from __future__ import annotations

import math
import time
import traceback

import numpy as np

from ..fit.run import fit_signal
from ..integrator import simulate_oscillator
from ..simulate import calibration_rest, prior_model, truth_from_prior
from ._stats import LEVELS

#: Number of posterior draws the truth is ranked among (ranks are 0..L).
N_RANK_DRAWS = 99
#: the unadjusted draws' ranks use ``SeedSequence([seed, index, UNADJUSTED_STREAM])``, apart from the
#: three streams spawned for the simulator, the fit and the ranks (which stay as they were)
UNADJUSTED_STREAM = 3
#: Derived and sampled quantities reported besides the knots.
SCALARS = ("omega0", "gamma", "zeta", "f0", "sigma_noise")


def parameter_names(n_knots: int, extra_names=()) -> list[str]:
    """Names of the calibrated quantities: the scalars, ``log_psd_0 .. log_psd_{K-1}``, then a phenomenon's."""
    return list(SCALARS) + [f"log_psd_{k}" for k in range(n_knots)] + list(extra_names)


def card_parameter_names(card, duration: float = 60.0, fps: float = 30.0) -> list[str]:
    """:func:`parameter_names` for a card as its calibration fits it (phenomenon bound)."""
    model = prior_model(card, int(round(duration * fps)), 1.0 / fps)
    return parameter_names(model.n_knots, model.names[model.n_base :])


def _flatten(p: dict, n_knots: int, extra_names=()) -> dict:
    """``{name: array}`` from :meth:`OscillatorModel.unpack` output (knots split out, then the extras)."""
    out = {k: np.asarray(p[k], float) for k in SCALARS}
    for k in range(n_knots):
        out[f"log_psd_{k}"] = np.asarray(p["log_psd_knots"][..., k], float)
    for name in extra_names:
        out[name] = np.asarray(p[name], float)
    return out


def simulation_seeds(seed: int, index: int):
    """``(simulator rng, fit seed, rank rng)`` for simulation ``index`` of a run seeded ``seed``."""
    sim_ss, fit_ss, rank_ss = np.random.SeedSequence([int(seed), int(index)]).spawn(3)
    return np.random.default_rng(sim_ss), int(fit_ss.generate_state(1)[0] % (2**31)), np.random.default_rng(rank_ss)


def ranks_and_coverage(draws: dict, truth: dict, rng: np.random.Generator, n_rank: int = N_RANK_DRAWS) -> dict:
    """Rank, randomised PIT and interval coverage of each truth among posterior draws.

    Parameters
    ----------
    draws : dict of name -> ndarray, shape (S,)
        Roughly independent posterior draws.
    truth : dict of name -> float
    rng : Generator
        Chooses the ``L = min(n_rank, S)`` rank draws and the PIT jitter.

    Returns
    -------
    dict with ``n_rank_draws`` (L) and, per name, ``rank`` (number of the
    L draws below the truth, 0..L), ``pit`` (``(rank + V) / (L + 1)``,
    ``V ~ U(0, 1)``: exactly uniform on (0, 1) for a calibrated posterior),
    ``covered`` (level -> bool, equal-tailed central intervals from all S
    draws) and the posterior ``q05, q50, q95``.
    """
    names = list(truth)
    s = len(draws[names[0]])
    n = min(n_rank, s)
    pick = rng.choice(s, size=n, replace=False)
    jitter = rng.random(len(names))
    out = {"n_rank_draws": int(n), "n_independent_draws": int(s), "parameters": {}}
    for j, name in enumerate(names):
        d = np.asarray(draws[name], float)
        t = float(truth[name])
        rank = int(np.sum(d[pick] < t))
        q = np.quantile(d, [0.05, 0.5, 0.95])
        cov = {}
        for level in LEVELS:
            lo, hi = np.quantile(d, [(1 - level) / 2, (1 + level) / 2])
            cov[str(level)] = bool(lo <= t <= hi)
        out["parameters"][name] = {
            "truth": t,
            "rank": rank,
            "pit": (rank + float(jitter[j])) / (n + 1),
            "covered": cov,
            "q05": float(q[0]),
            "q50": float(q[1]),
            "q95": float(q[2]),
        }
    return out


def run_simulation(card, index: int, seed: int, duration: float, fps: float) -> dict:
    """Simulate, fit and rank one simulation; never raises (a crash becomes a ``failed`` record).

    Parameters
    ----------
    card : Card
    index : int
        Simulation number within the run (0-based).
    seed : int
        The run's seed; the simulation's randomness is ``SeedSequence([seed, index])``.
    duration, fps : float
        Record length (s) and frame rate (1/s): ``N = round(duration * fps)``.

    Returns
    -------
    dict
        A JSON-ready record (``status`` = ``ok`` or ``failed``).
    """
    t0 = time.perf_counter()
    rec = {"index": int(index), "seed": [int(seed), int(index)], "status": "ok"}
    try:
        sim_rng, fit_seed, rank_rng = simulation_seeds(seed, index)
        rec["fit_seed"] = fit_seed
        kwargs, theta_true = truth_from_prior(card, duration, fps, sim_rng)
        sim = simulate_oscillator(duration=duration, fps=fps, rng=sim_rng, **kwargs)
        fit = fit_signal(sim.y, 1.0 / fps, card, method="bayes", seed=fit_seed, progress=False, rest=calibration_rest(card))
        run = fit.run
        tau_max = float(np.nanmax(run.tau)) if np.all(np.isfinite(run.tau)) else float(run.n_steps) / 10
        step = max(1, int(math.ceil(tau_max / run.thin)))
        theta = fit.theta[:, ::step]  # (chains, draws, D), roughly independent
        flat = theta.reshape(-1, theta.shape[-1])
        model = fit.model
        extra = model.names[model.n_base :]
        draws = _flatten(model.unpack(flat), model.n_knots, extra)
        truth = {k: float(v) for k, v in _flatten(model.unpack(theta_true), model.n_knots, extra).items()}
        rec.update(ranks_and_coverage(draws, truth, rank_rng))
        sw = fit.sandwich
        if sw is not None:
            # the same fit's draws before the sandwich map (the draws themselves where it was not
            # applied): what the card would give without it
            before = sw.theta_unadjusted if sw.applied else fit.theta
            raw = before[:, ::step].reshape(-1, theta.shape[-1])
            raw_draws = _flatten(model.unpack(raw), model.n_knots, extra)
            raw_rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), UNADJUSTED_STREAM]))
            rec["unadjusted"] = ranks_and_coverage(raw_draws, truth, raw_rng)["parameters"]
            rec["curvature_ratios"] = [float(r) for r in sw.ratios]
            rec["sandwich"] = {"applied": sw.applied, "mapped_outside_prior": sw.outside,
                               "draws_spread": [float(v) for v in sw.spread]}
        rec["sampler"] = {
            "n_steps": int(run.n_steps),
            "tau_max": tau_max,
            "thin_stored": int(run.thin),
            "thin_extra": step,
            "cap_hit": bool(run.cap_hit),
            "walkers_excluded": int(len(fit.walkers_excluded)),
            "mean_acceptance": float(np.mean(run.acceptance)),
        }
        rec["warnings"] = list(fit.warnings)
    except Exception:  # recorded, not fatal: the record carries the traceback
        rec["status"] = "failed"
        rec["error"] = traceback.format_exc()
    rec["elapsed_s"] = time.perf_counter() - t0
    return rec
