"""Finding the mode: starting points from the periodogram and the prior, and the optimiser's runs.

:func:`find_mode` is the fit's step; :class:`Mode` carries the best point and
every optimiser result (later steps restart from the best of them).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import OscillatorModel
from .paper import PaperEstimate
from .sampler import find_map


@dataclass
class Mode:
    """The posterior's mode as found: ``theta`` (D,), its log posterior, and every optimiser result
    ``(log posterior, theta)`` so far (best first within each search)."""

    theta: np.ndarray
    log_prob: float
    results: list

    def refit(self, model: OscillatorModel, starts) -> "Mode":
        """The mode of ``model`` (a new likelihood) from ``starts``; the results are appended."""
        best, best_lp, more = find_map(model, starts)
        return Mode(best, best_lp, self.results + more)


def find_mode(model: OscillatorModel, paper: PaperEstimate, settings, rng: np.random.Generator) -> Mode:
    """The mode from :func:`candidate_starts` (and, with ``sampler.screen_draws``, :func:`screened_starts`
    through :func:`staged_map`)."""
    starts = candidate_starts(model, paper, settings.n_starts)
    if settings.screen_draws > 0:
        starts += screened_starts(model, paper, settings.screen_draws, rng)
        return Mode(*staged_map(model, starts))
    return Mode(*find_map(model, starts))


def _peaks(values, k):
    """Indices of the ``k`` highest local maxima of ``values`` (3-bin smoothed)."""
    sm = np.convolve(values, np.ones(3) / 3, mode="same")
    idx = [i for i in range(1, len(sm) - 1) if sm[i] >= sm[i - 1] and sm[i] >= sm[i + 1]]
    return sorted(idx, key=lambda i: -sm[i])[:k]


def whitened_log_power(omega, power, cells: int = 60, half_width: int = 3):
    """``ln`` periodogram minus its smooth trend in log-frequency (a red background removed).

    On a red force spectrum the highest bins of the raw periodogram sit at the
    low-frequency end (it fools the paper's peak picking); the
    resonance stands out once the trend is taken away.
    """
    lp = np.log(power + 1e-300)
    lf = np.log(omega)
    edges = np.linspace(lf[0], lf[-1] + 1e-12, cells + 1)
    cell = np.clip(np.searchsorted(edges, lf, side="right") - 1, 0, cells - 1)
    med = np.array([np.median(lp[cell == c]) if np.any(cell == c) else np.nan for c in range(cells)])
    centres = 0.5 * (edges[1:] + edges[:-1])
    ok = np.isfinite(med)
    med = np.interp(centres, centres[ok], med[ok])
    kernel = np.ones(2 * half_width + 1) / (2 * half_width + 1)
    trend = np.convolve(np.pad(med, half_width, mode="edge"), kernel, mode="valid")
    return lp - np.interp(lf, centres, trend)


def candidate_starts(model: OscillatorModel, paper: PaperEstimate, n_starts: int):
    """Starting points: the paper's estimate, the peaks of the whitened and of the raw
    periodogram, each with two damping guesses; every candidate frequency gets a start
    before any gets a second one."""
    omegas = [paper.omega0]
    omegas += [float(paper.omega[i]) for i in _peaks(whitened_log_power(paper.omega, paper.power), 3)]
    omegas += [float(paper.omega[i]) for i in _peaks(paper.power, 2)]
    d_omega = 2 * np.pi / (model.n * model.dt)
    cands = [(w, max(paper.gamma, d_omega)) for w in omegas] + [(w, 0.1 * w) for w in omegas]
    seen, starts = set(), []
    for w, g in cands:
        key = (round(np.log(w), 2), round(np.log(g), 1))
        if key in seen:
            continue
        seen.add(key)
        w_c, g_c, s_c = model.clip_to_prior(w, g, max(paper.sigma_noise, 1e-12))
        knots = model.knots_from_data(w_c, g_c, s_c)
        starts.append(model.pack(w_c, g_c, s_c, knots))
        if len(starts) >= n_starts:
            break
    return starts


#: Screened prior draws kept as optimiser starts (distinct in ``ln omega0`` by :data:`SCREEN_SEPARATION`).
SCREEN_KEEP = 6
SCREEN_SEPARATION = 0.1
#: Iterations of the first, ``(omega0, gamma)``-fixed stage of a staged start, and how many starts go on.
STAGE_ITER = 60
STAGE_KEEP = 8


def screened_starts(model: OscillatorModel, paper: PaperEstimate, n_draws: int, rng: np.random.Generator, keep: int = SCREEN_KEEP):
    """The best of ``n_draws`` prior draws, each rescaled to the data's variance, as optimiser starts.

    A boat's posterior has modes in which the resonance and the wave peak trade
    places; the periodogram's peaks alone miss a resonance the hull barely
    drives, and an optimiser started there ends far below the true mode.  Each draw gets the data's
    noise level and knots at zero, and its force scale (the phenomenon's
    :meth:`scale_coordinate`, else the knots) set so that the expected
    periodogram sums to the observed one; draws are ranked by log posterior
    and kept when their ``ln omega0`` differ by at least :data:`SCREEN_SEPARATION`.
    """
    theta = model.sample_prior(rng, n_draws)
    theta[:, 3 : 3 + model.n_knots] = model.phenomenon.screen_knot_level(model.card)
    _, _, s_c = model.clip_to_prior(paper.omega0, paper.gamma, max(paper.sigma_noise, 1e-12))
    theta[:, 2] = np.log(s_c)
    lam, force_part = model.expected_power(theta)
    noise = (lam - force_part).sum(axis=1)
    total = float(model.power.sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        log_c = np.log(np.maximum(total - noise, 0.05 * total) / force_part.sum(axis=1))
    log_c = np.where(np.isfinite(log_c), log_c, 0.0)
    scale = model.phenomenon.scale_coordinate(model)
    if scale is None:
        theta[:, 3 : 3 + model.n_knots] += log_c[:, None]
    else:
        theta[:, scale[0]] += log_c / scale[1]
    lp = model(theta)
    picked = []
    for j in np.argsort(-lp):
        if not np.isfinite(lp[j]) or len(picked) >= keep:
            break
        if all(abs(theta[j, 0] - theta[k, 0]) >= SCREEN_SEPARATION for k in picked):
            picked.append(j)
    return [theta[j] for j in picked]


def staged_map(model: OscillatorModel, starts):
    """:func:`find_map` after a first stage that holds ``(omega0, gamma)`` at each start's values.

    Started at a candidate resonance with the spectrum's and hull's parameters
    at their prior medians, a free optimiser drifts to the nearest mode that
    explains the periodogram's biggest features, often with the resonance
    moved onto the wave peak; fitting the rest first keeps each candidate
    resonance in the race.  The :data:`STAGE_KEEP` best after the stage are
    optimised freely.
    """
    held = model.phenomenon.staged_hold(model)
    first = []
    for x0 in starts:
        bounds = [(None, None)] * model.ndim
        for col in [0, 1, *held]:
            bounds[col] = (x0[col], x0[col])
        try:
            x1, lp1, _ = find_map(model, [x0], bounds=bounds, maxiter=STAGE_ITER)
        except RuntimeError:  # no finite start
            continue
        first.append((lp1, x1))
    first.sort(key=lambda r: -r[0])
    best, best_lp, results = find_map(model, [x for _, x in first[:STAGE_KEEP]])
    return best, best_lp, results + [(lp, x) for lp, x in first[STAGE_KEEP:]]
