"""From a :class:`~vida_bayes.fit.run.FitResult` to the fit folder.

* ``posterior.nc`` — ArviZ InferenceData (NetCDF): posterior (walkers as
  chains), ``sample_stats`` (``lp``), ``observed_data`` (the signal) and
  ``constant_data`` (time, knot frequencies); format version in its attributes.
* ``summary.json`` — per scalar quantity ``mean, sd, q05, q50, q95, r_hat,
  ess_bulk``; the paper estimator under ``"paper"``; diagnostics under
  ``"sampler"``; ``"warnings"``.
* ``force_draws.nc`` — posterior draws of ``u(t)`` (signal/s²).
* ``paper_spectrum.csv`` and ``paper_force.csv`` — the paper's Fig. 4–6 data.

ArviZ and emcee are imported inside the functions that use them (``import vida_bayes`` stays cheap).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import platform
import sys

import numpy as np

from .. import __version__
from ..tracks_io import format_table
from .proposals import FLOOR_WEIGHT
from .sandwich import CURVATURE_MAX_RATIO, SANDWICH_MAX_SPREAD

#: Bumped when the fit folder's layout changes; ``vida report`` checks it.
FORMAT_VERSION = 1

SCALARS = ("omega0", "gamma", "zeta", "f0", "sigma_noise", "force_mean", "x_rest")
UNITS = {
    "omega0": "rad/s",
    "gamma": "1/s",
    "zeta": "1",
    "f0": "Hz",
    "sigma_noise": "signal",
    "force_mean": "signal/s^2",
    "x_rest": "signal",
}


def posterior_dict(result) -> dict:
    """Posterior arrays by name, each (chains, draws[, knot])."""
    p = result.physical()
    out = {k: p[k] for k in SCALARS}
    out["log_force_psd"] = p["log_psd_knots"]
    for name in extra_names(result.model):
        raw = name.replace("jonswap_", "")
        out[name] = np.exp(p["log_" + raw]) if ("log_" + raw) in p else p[raw]
    return out


def extra_names(model) -> list:
    """The phenomenon's sampled parameters, by physical name (``log_kappa`` -> ``kappa``)."""
    names = []
    for name in model.names[model.n_base :]:
        if name == "x_rest":
            continue  # already among SCALARS
        names.append(name[4:] if name.startswith("log_") else name)
    return [("jonswap_" + n if n in ("hs", "tp") else n) for n in names]


def draw_summary(draws) -> dict:
    """Summary of independent draws (no chains): ``r_hat`` is ``None``, ``ess_bulk`` from ArviZ on one chain."""
    import warnings

    import arviz as az

    flat = np.asarray(draws, dtype=float).ravel()
    flat = flat[np.isfinite(flat)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ess = float(az.ess(flat[None, :], method="bulk")) if flat.size > 3 else float("nan")
    out = _quantity_summary(flat, float("nan"), ess)
    out["r_hat"] = None
    return out


def _quantity_summary(draws, rhat, ess) -> dict:
    flat = np.asarray(draws).ravel()
    q05, q50, q95 = np.percentile(flat, [5, 50, 95])
    return {
        "mean": float(np.mean(flat)),
        "sd": float(np.std(flat, ddof=1)) if flat.size > 1 else 0.0,
        "q05": float(q05),
        "q50": float(q50),
        "q95": float(q95),
        "r_hat": float(rhat),
        "ess_bulk": float(ess),
    }


def to_inference_data(result, t=None, extra_posterior=None, attrs=None):
    """ArviZ InferenceData of a Bayesian fit (public ``from_dict`` API only)."""
    import arviz as az

    post = posterior_dict(result)
    if extra_posterior:
        post.update(extra_posterior)
    model = result.model
    n = model.n
    t = np.arange(n) * model.dt if t is None else np.asarray(t)
    base_attrs = {
        "vida_bayes_format_version": FORMAT_VERSION,
        "vida_bayes_version": __version__,
        "card": model.card.name,
        "likelihood": model.likelihood.name,
        "seed": int(result.seed),
        "dt": float(model.dt),
    }
    if attrs:
        base_attrs.update(attrs)
    return az.from_dict(
        posterior=post,
        sample_stats={"lp": result.lp},
        observed_data={"y": model.y},
        constant_data={"t": t, "knots_hz": model.knots_hz},
        coords={"knot": np.arange(model.n_knots), "time": np.arange(n), "knot_index": np.arange(model.n_knots)},
        dims={"log_force_psd": ["knot"], "y": ["time"], "t": ["time"], "knots_hz": ["knot_index"]},
        attrs=base_attrs,
    )


def summarize_posterior(idata, names) -> dict:
    """``{name: {mean, sd, q05, q50, q95, r_hat, ess_bulk}}`` with ArviZ's r_hat and bulk ESS."""
    import warnings

    import arviz as az

    with warnings.catch_warnings():  # constant quantities (e.g. x_rest = data mean) have no r_hat
        warnings.simplefilter("ignore", RuntimeWarning)
        rhat = az.rhat(idata, var_names=list(names))
        ess = az.ess(idata, var_names=list(names), method="bulk")
    out = {}
    for name in names:
        da = idata.posterior[name]
        if da.ndim == 2:
            out[name] = _quantity_summary(da.values, rhat[name].values, ess[name].values)
    return out


def versions() -> dict:
    import arviz
    import emcee
    import scipy

    return {
        "vida_bayes": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "emcee": emcee.__version__,
        "arviz": arviz.__version__,
    }


def provenance(command=None) -> dict:
    return {
        "command": " ".join(command) if command else None,
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
        "platform": sys.platform,
    }


def paper_parameters(paper) -> dict:
    """The paper's point estimates in the ``parameters`` layout (no spread, no diagnostics)."""
    out = {}
    for k in ("omega0", "gamma", "zeta", "f0", "sigma_noise"):
        v = float(getattr(paper, k))
        out[k] = {"mean": v, "sd": None, "q05": None, "q50": v, "q95": None, "r_hat": None, "ess_bulk": None}
    return out


def comparison(params: dict, paper) -> dict:
    """Posterior against the paper's estimator: is the paper's value inside the 90 % interval?"""
    out = {}
    for k in ("omega0", "gamma", "zeta", "f0", "sigma_noise"):
        s = params[k]
        v = float(getattr(paper, k))
        out[k] = {
            "paper": v,
            "posterior_q50": s["q50"],
            "posterior_q05": s["q05"],
            "posterior_q95": s["q95"],
            "paper_inside_90": bool(s["q05"] <= v <= s["q95"]),
            "paper_minus_median_in_sd": (v - s["q50"]) / s["sd"] if s["sd"] else None,
        }
    return out


def sampler_summary(result) -> dict:
    run = result.run
    names = result.model.names
    return {
        "n_walkers": int(run.chain.shape[1]),
        "n_steps": int(run.n_steps),
        "burn_in": int(run.burn_in),
        "thin": int(run.thin),
        "n_draws": int(result.theta.shape[0] * result.theta.shape[1]),
        "tau": {name: float(v) for name, v in zip(names, run.tau)},
        "tau_max": float(np.nanmax(run.tau)),
        "chain_over_tau": float(run.n_steps / np.nanmax(run.tau)),
        "acceptance_fraction": float(np.mean(run.acceptance)),
        "acceptance_fraction_min": float(np.min(run.acceptance)),
        "converged": bool(run.converged),
        "cap_hit": bool(run.cap_hit),
        "walkers_excluded": [int(i) for i in result.walkers_excluded],
        "walkers_reseeded_in_warmup": int(run.n_reset),
        "moves": _moves_text(run),
        "likelihood": result.model.likelihood.name,
        "independence_acceptance": float(getattr(run, "independence_acceptance", 0.0)),
        "bin_weights": _bin_weights_summary(result),
        "curvature_adjustment": _curvature_summary(result),
        "settings": dataclasses.asdict(result.model.card.sampler),
        "map_log_prob": float(result.map_log_prob),
        "n_optimizer_starts": int(result.n_starts),
        "tau_history": [[int(a), float(b)] for a, b in run.tau_history],
        "elapsed_s": float(result.elapsed_s),
    }


def _bin_weights_summary(result):
    """The weights' total against the number of bins (the record's effective bins), or ``None``."""
    w = result.model.likelihood.weights
    if w is None:
        return None
    return {"effective_bins": float(np.sum(w)), "n_bins": int(len(w)), "min": float(np.min(w))}


def _curvature_summary(result):
    """The sandwich map's information ratios (1: the Whittle curvature was right) and diagnostics, or ``None``."""
    sw = result.sandwich
    if sw is None:
        return None
    r = np.asarray(sw.ratios, dtype=float)
    # the sandwich map only narrows: a ratio below 1 is applied as 1
    spread = sw.spread
    return {"kind": "sandwich", "informed_directions": int(r.size), "ratio_min": float(r.min()) if r.size else 1.0,
            "ratio_max": float(r.max()) if r.size else 1.0,
            "clipped": int(np.sum((r < 1.0) | (r > CURVATURE_MAX_RATIO))),
            "applied": sw.applied, "mapped_outside_prior": sw.outside,
            "conditional_on": list(result.model.card.sandwich_conditional_on),
            "draws_spread_max": float(np.max(spread)) if spread is not None and len(spread) else None,
            # directions the map left alone: the draws there are wider than the mode's Gaussian
            "wide_directions_left_alone": int(np.sum(spread > SANDWICH_MAX_SPREAD)) if spread is not None else 0}


def _moves_text(run) -> str:
    floor = bool(getattr(run, "floor_coordinates", False))
    share = 1.0 - FLOOR_WEIGHT if floor else 1.0
    w = float(getattr(run, "independence_weight", 0.0))
    de = 1.0 - w
    text = f"DEMove {0.8 * de * share:.2f} + DESnookerMove {0.2 * de * share:.2f}"
    if w > 0:
        kind = getattr(run, "independence_proposal", "Student-t")
        text = f"{kind} independence MH {w * share:.2f} + " + text
    if floor:
        text += f" + noise-floor split random walk {FLOOR_WEIGHT:.2f}, in floor coordinates (ln F, ln A/B)"
    return text


def diagnostic_warnings(params: dict, min_ess: float = 400.0) -> list:
    out = []
    for name, s in params.items():
        if s.get("r_hat") is not None and np.isfinite(s["r_hat"]) and s["r_hat"] > 1.01:
            out.append(f"r_hat of {name} is {s['r_hat']:.3f} > 1.01: the walkers disagree; run longer")
        if s.get("ess_bulk") is not None and np.isfinite(s["ess_bulk"]) and s["ess_bulk"] < min_ess:
            out.append(f"bulk ESS of {name} is {s['ess_bulk']:.0f} < {min_ess:g}: intervals are noisy; run longer")
    return out


def prior_dominance_warnings(result, params) -> list:
    """Warn where the posterior is nearly as wide as the prior (the data say little)."""
    out = []
    card = result.model.card
    for name in ("omega0", card.damping, "sigma_noise"):
        prior = card.priors[name]
        lo, hi = prior.bounds()
        if lo is None:
            width = 2 * 1.645 * prior.b
        else:
            width = 0.9 * (hi - lo)
        draws = np.log(np.asarray(result.physical()[name]).ravel())
        q05, q95 = np.percentile(draws, [5, 95])
        if (q95 - q05) > 0.7 * width:
            out.append(f"the posterior of {name} is {100 * (q95 - q05) / width:.0f}% as wide as its prior: the data hardly constrain it")
    return out


def paper_tables(paper, t) -> tuple[str, str]:
    """CSV text of the paper's spectrum analysis (Figs. 4–5) and rebuilt force (Fig. 6)."""
    spec = format_table(
        {
            "omega": paper.omega,
            "power": paper.power,
            "force_psd": paper.force_psd,
            "noise_psd": paper.noise_psd,
            "snr": paper.snr,
            "in_band": paper.band_mask.astype(int),
        }
    )
    force = format_table({"t": np.asarray(t, dtype=float), "u": paper.force})
    return spec, force
