"""Model criticism: a posterior predictive check of the periodogram.

If the card's model is right, the standardised residuals ``r_k = I_k / lambda_k(theta)``
of the tapered periodogram ``I_k`` against its expectation ``lambda_k`` are
draws of about ``Exp(1)`` with no structure in frequency.  A wrong sea (a
bimodal swell and wind sea fitted with one JONSWAP peak), a second mode or a
wrong noise model leave either bands of frequency where the residuals are
systematically above or below 1, or a distribution with the wrong tails.

The check (Gelman, Meng & Stern 1996) compares discrepancies of the data with
those of replicated periodograms, one per posterior draw ``theta_s``:

* **Replicates.** For each draw, a Gaussian record of the model's own
  autocovariance at ``theta_s`` (the oscillator driven by the force spectrum
  and the phenomenon's gain, aliases included, plus white tracking noise),
  simulated exactly by circulant embedding on ``2N`` points, then its mean
  removed, tapered and transformed exactly as the data are.  The replicated
  bins therefore carry the correlation that tapering and leakage give the real
  ones (a Whittle-style independent ``Exp(1) lambda_k`` replicate would not,
  and would call the leakage-correlated bins below a sea's cut-off a misfit).
* **Discrepancies**, each computed for the data and for the replicate under
  the same ``theta_s``: (1) ``band_max``, the largest standardised deviation of
  the band-smoothed log residual ``z_b = ln mean_{k in b} r_k`` over bands
  log-spaced in frequency (:func:`frequency_bands`) at several widths
  (:data:`BAND_SCALES`: a scan over scales, so that a misfit spread over two
  narrow bands is seen whole in a wider one), standardised by the replicates'
  mean and sd of ``z_b``: a localised misfit; (2) ``band_sq``, the mean square
  of the deviations over the :data:`N_BANDS` bands: a broad misfit of the shape
  (both over the signal's band, where the oscillator and its force are at least
  half the expected power: above it the bins are tracking noise); (3)
  ``cvm``, the Cramér–von Mises distance of all ``r_k`` from ``Exp(1)``: the
  wrong distribution; (4) ``freq_corr``, a Ljung–Box-type portmanteau over
  frequency, ``sum_{l=1}^{L} rho_l²`` (:data:`CORRELATION_LAGS` lags) of the
  autocorrelation along frequency of the residuals' normal scores
  ``Phi^-1(1 - e^-r_k)`` over the signal's band (:func:`frequency_correlation`):
  structure in frequency.  It is there for the misfit a fitted model
  *absorbs*: on a real sea fitted with one JONSWAP peak, the resonance, the
  damping and the hull move until the band means agree with the data's
  (``band_*`` see nothing), yet the residuals still run low over the trough
  between swell and wind sea and high just below the resonance, in runs of a
  few to tens of bins that independent ``Exp(1)`` draws do not make.  A
  cumulative (Bartlett-type) sum of the residuals over frequency was tried
  and does not see it: the fit removes the broad, low-order structure a
  cumulative sum measures, not the runs.
* **p-value.** The four are combined by their smallest tail probability
  under the replicates (the min-p statistic, calibrated by the same
  replicates), and the posterior predictive p-value is the fraction of draws
  whose replicate is at least as extreme as the data.  Below
  :data:`MISFIT_ALPHA` the fit is flagged: its intervals assume a model the
  record contradicts.

Posterior predictive p-values are conservative (not uniform, more often near
0.5), so the false-alarm rate at ``alpha`` is at most about ``alpha`` on
records the model does describe.  The rate measured on the cards' own
calibration simulations (generic oscillator, cantilever tree, sailboat pitch),
the power on records with a second mode and the real-sea cases are in
``reports/real_seas.md`` (``benchmarks/real_seas.py``); ``docs/seas.md``
states the test.

The core (:func:`posterior_predictive_check` and its helpers) takes arrays;
:func:`criticise_fit` is the adapter from a fit's model and draws.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtri

from ..tracks_io import format_table
from .likelihood import TAPER_FRACTION, debiased_kind, taper

__all__ = [
    "MISFIT_ALPHA",
    "CRITICISM_FILE",
    "CriticismResult",
    "p_value_text",
    "frequency_bands",
    "band_log_means",
    "cvm_exponential",
    "circulant_eigenvalues",
    "gaussian_records",
    "tapered_periodograms",
    "posterior_predictive_check",
    "criticise_fit",
    "plot_criticism",
    "draw_criticism",
    "signal_bins",
    "pointwise_whittle",
    "loo_over_bins",
    "compare_models",
]

#: The posterior predictive p-value below which a fit is flagged as a misfit.
MISFIT_ALPHA = 0.01
#: Posterior draws (each with one replicated periodogram) the check uses.
N_DRAWS = 400
#: Bands log-spaced over the record's bins (the figure's and ``band_sq``'s), and the fewest bins a band may
#: hold (smaller ones merge).
N_BANDS = 16
MIN_BAND_BINS = 4
#: The band counts ``band_max`` scans (each log-spaced over the signal's band).
BAND_SCALES = (4, 8, 16, 32)
#: The band statistics look at the bins from the first to the last where the signal (oscillator and force,
#: posterior median) is at least this share of the expected periodogram (:func:`signal_bins`).
SIGNAL_SHARE = 0.5
#: The fit folder's table of the check's per-bin residuals (``vida fit`` writes it, ``vida report`` draws it).
CRITICISM_FILE = "criticism.csv"
#: ``SeedSequence([fit seed, CRITICISM_STREAM])`` chooses the draws and the replicates.
CRITICISM_STREAM = 28
#: The lags (bins) ``freq_corr`` sums the residuals' squared autocorrelation over.
CORRELATION_LAGS = 10
#: Every discrepancy the check computes; :data:`STATISTICS` are those combined into its p-value.
CANDIDATES = ("band_max", "band_sq", "cvm", "freq_corr")
STATISTICS = ("band_max", "band_sq", "cvm", "freq_corr")


@dataclass
class CriticismResult:
    """The posterior predictive check of one fit's periodogram.

    Attributes
    ----------
    p_value : float
        Posterior predictive p-value of the combined (min-p) discrepancy.
    p_values : dict
        Each discrepancy's own posterior predictive p-value.
    alpha : float
        The threshold; ``misfit`` is ``p_value < alpha``.
    freq_hz : ndarray, shape (M,)
        The analysis bins' frequencies (Hz).
    residuals : ndarray, shape (M,)
        ``I_k / lambda_k`` at the draws' median ``lambda_k``.
    replicate_residuals : ndarray, shape (M,)
        One replicate's residuals, for the figure (what the model expects).
    band_edges_hz : ndarray, shape (B + 1,)
    band_ratio : ndarray, shape (B,)
        The data's band mean of ``r_k`` (median over draws).
    band_replicate_q05, band_replicate_q95 : ndarray, shape (B,)
        The replicates' 5 and 95 % points of the same.
    n_draws : int
    statistics : dict
        Each discrepancy's median over draws for the data and its replicates' 5–95 % range.
    """

    p_value: float
    p_values: dict
    alpha: float
    freq_hz: np.ndarray
    residuals: np.ndarray
    replicate_residuals: np.ndarray
    band_edges_hz: np.ndarray
    band_ratio: np.ndarray
    band_replicate_q05: np.ndarray
    band_replicate_q95: np.ndarray
    n_draws: int
    statistics: dict = field(default_factory=dict)
    #: every band ``band_max`` scans: edges (Hz, shape (K, 2)), the data's band mean of ``r_k`` and its
    #: standardised deviation (medians over draws)
    scan_edges_hz: np.ndarray = None
    scan_ratio: np.ndarray = None
    scan_deviation: np.ndarray = None

    @property
    def misfit(self) -> bool:
        return bool(self.p_value < self.alpha)

    def worst_band(self) -> tuple[float, float, float]:
        """``(lo_hz, hi_hz, ratio)`` of the scanned band with the largest standardised deviation (median over draws)."""
        b = int(np.argmax(np.abs(self.scan_deviation)))
        return float(self.scan_edges_hz[b, 0]), float(self.scan_edges_hz[b, 1]), float(self.scan_ratio[b])

    def p_text(self) -> str:
        return p_value_text(self.p_value, self.n_draws)

    @property
    def warning(self) -> str | None:
        """A warning beginning ``model misfit:`` when the check fails, else ``None``."""
        if not self.misfit:
            return None
        lo, hi, ratio = self.worst_band()
        return (f"model misfit: the periodogram departs from the card's model more than its posterior predicts "
                f"(posterior predictive check of I/lambda, {self.p_text()} < {self.alpha:g}; largest departure "
                f"{lo:.3g}-{hi:.3g} Hz, where the power is {ratio:.2g} times the model's): the intervals assume "
                "the card's model and may be wrong")

    def table(self) -> str:
        """CSV text of the per-bin arrays the figure draws: ``freq_hz`` (Hz), ``residual`` and ``replicate_residual``."""
        return format_table({"freq_hz": self.freq_hz, "residual": self.residuals,
                             "replicate_residual": self.replicate_residuals})

    @classmethod
    def from_saved(cls, saved: dict, table: dict) -> "CriticismResult":
        """The result again from its :meth:`as_dict` (``summary.json``'s ``criticism``) and :meth:`table` columns.

        Enough for :func:`draw_criticism` and :attr:`warning`; the scanned bands are not saved, so the worst
        band is the saved one.
        """
        bands = saved["bands"]
        lo, hi = saved["worst_band_hz"]
        return cls(p_value=float(saved["p_value"]), p_values=dict(saved["p_values"]), alpha=float(saved["alpha"]),
                   freq_hz=np.asarray(table["freq_hz"], float), residuals=np.asarray(table["residual"], float),
                   replicate_residuals=np.asarray(table["replicate_residual"], float),
                   band_edges_hz=np.asarray(bands["edges_hz"], float), band_ratio=np.asarray(bands["observed_ratio"], float),
                   band_replicate_q05=np.asarray(bands["replicated_q05"], float),
                   band_replicate_q95=np.asarray(bands["replicated_q95"], float), n_draws=int(saved["n_draws"]),
                   statistics=dict(saved.get("statistics") or {}), scan_edges_hz=np.array([[lo, hi]], float),
                   scan_ratio=np.array([saved["worst_band_ratio"]], float), scan_deviation=np.ones(1))

    def as_dict(self) -> dict:
        """JSON-ready summary (no per-bin arrays: those are :meth:`table`)."""
        lo, hi, ratio = self.worst_band()
        return {
            "test": ("posterior predictive check of the tapered periodogram's residuals I/lambda: min-p of "
                     "band_max (log band means, scanned over 4-32 log-spaced bands), band_sq (16 bands), cvm "
                     f"(Cramér-von Mises against Exp(1)) and freq_corr (squared autocorrelation along frequency "
                     f"of the residuals' normal scores, lags 1-{CORRELATION_LAGS}); replicates are Gaussian records of "
                     "the model's autocovariance, tapered as the data"),
            "p_value": float(self.p_value),
            "p_values": {k: float(v) for k, v in self.p_values.items()},
            "alpha": float(self.alpha),
            "misfit": self.misfit,
            "n_draws": int(self.n_draws),
            "statistics": self.statistics,
            "bands": {
                "edges_hz": [float(v) for v in self.band_edges_hz],
                "observed_ratio": [float(v) for v in self.band_ratio],
                "replicated_q05": [float(v) for v in self.band_replicate_q05],
                "replicated_q95": [float(v) for v in self.band_replicate_q95],
            },
            "worst_band_hz": [lo, hi],
            "worst_band_ratio": ratio,
        }


def p_value_text(p: float, n_draws: int) -> str:
    """``"p = 0.123"``, or ``"p < 0.0025"`` below the resolution ``1 / n_draws`` of a p-value from ``n_draws`` replicates."""
    floor = 1.0 / max(int(n_draws), 1)
    return f"p < {floor:.2g}" if p < floor else f"p = {p:.3g}"


# -- the core: arrays in, arrays out ------------------------------------------------------------

def frequency_bands(freq, n_bands: int = N_BANDS, min_bins: int = MIN_BAND_BINS):
    """Contiguous bands of bins, log-spaced in frequency, each of at least ``min_bins`` bins.

    Parameters
    ----------
    freq : ndarray, shape (M,)
        Increasing positive frequencies (Hz).

    Returns
    -------
    starts : ndarray of int, shape (B,)
        Index of each band's first bin (for ``np.add.reduceat``).
    edges_hz : ndarray, shape (B + 1,)
        The bands' frequency edges (the first bin's and past the last bin's frequency).
    """
    freq = np.asarray(freq, dtype=float)
    m = len(freq)
    if m < min_bins:
        raise ValueError(f"need at least {min_bins} bins, got {m}")
    edges = np.exp(np.linspace(np.log(freq[0]), np.log(freq[-1]), n_bands + 1))
    starts = np.unique(np.searchsorted(freq, edges[:-1], side="left"))
    bounds = list(starts) + [m]
    kept = [bounds[0]]
    for b in bounds[1:-1]:
        if b - kept[-1] >= min_bins:
            kept.append(b)
    if m - kept[-1] < min_bins and len(kept) > 1:
        kept.pop()  # the last band is too small: merge it into the one before
    starts = np.asarray(kept, dtype=int)
    df = freq[1] - freq[0] if m > 1 else freq[0]
    edges_hz = np.append(freq[starts], freq[-1] + df)
    return starts, edges_hz


def band_log_means(ratio, starts) -> np.ndarray:
    """``ln`` of the mean of ``ratio`` (..., M) over each band (:func:`frequency_bands`), shape (..., B)."""
    ratio = np.asarray(ratio, dtype=float)
    counts = np.diff(np.append(starts, ratio.shape[-1]))
    with np.errstate(divide="ignore"):
        return np.log(np.add.reduceat(ratio, starts, axis=-1) / counts)


def cvm_exponential(ratio) -> np.ndarray:
    """Cramér–von Mises distance ``W²`` of each row of ``ratio`` (..., M) from ``Exp(1)``.

    ``W² = 1/(12 M) + sum_i (F(r_(i)) - (2i - 1)/(2M))²`` with ``F(r) = 1 - e^-r``
    and ``r_(i)`` the sorted values.
    """
    r = np.sort(np.asarray(ratio, dtype=float), axis=-1)
    m = r.shape[-1]
    u = -np.expm1(-r)
    grid = (2 * np.arange(1, m + 1) - 1) / (2.0 * m)
    return 1.0 / (12 * m) + np.sum((u - grid) ** 2, axis=-1)


def normal_scores(ratio) -> np.ndarray:
    """``Phi^-1(1 - exp(-r))``: residuals that are ``Exp(1)`` become standard normal (clipped at 1e-12 tails)."""
    u = np.clip(-np.expm1(-np.asarray(ratio, dtype=float)), 1e-12, 1 - 1e-12)
    return ndtri(u)


def frequency_correlation(ratio, lags: int = CORRELATION_LAGS) -> np.ndarray:
    """Ljung–Box-type portmanteau over frequency: ``sum_{l=1}^{L} rho_l²`` of each row of ``ratio`` (..., M).

    ``rho_l`` is the lag-``l`` autocorrelation, along frequency, of the residuals' normal scores
    (:func:`normal_scores`; rank-like, so that a few tiny ``r_k`` do not dominate as their logarithms
    would).  Residuals of a model that describes the record are nearly independent from bin to bin
    (the taper correlates neighbours a little, and the replicates carry the same); a shape the model
    misses over a few bins, or a record whose power changes during it, makes neighbours alike.
    """
    z = normal_scores(ratio)
    z = z - z.mean(axis=-1, keepdims=True)
    den = np.maximum(np.sum(z * z, axis=-1), 1e-300)
    lags = min(int(lags), z.shape[-1] - 1)
    return sum((np.sum(z[..., l:] * z[..., :-l], axis=-1) / den) ** 2 for l in range(1, lags + 1))


def circulant_eigenvalues(autocov) -> np.ndarray:
    """Eigenvalues of the ``2N``-point circulant embedding of an autocovariance at lags ``0..N``.

    Parameters
    ----------
    autocov : ndarray, shape (S, N + 1)
        Autocovariance at lags 0..N (signal units²).

    Returns
    -------
    ndarray, shape (S, N + 1)
        The real DFT of the even sequence ``c_0 .. c_N, c_{N-1} .. c_1``,
        negative rounding clipped to 0.  When ``c`` comes from a non-negative
        spectrum on the grid of ``1/(2 N T)`` (as the debiased likelihood's does)
        they are that spectrum's samples, so the embedding is exact.
    """
    c = np.atleast_2d(np.asarray(autocov, dtype=float))
    row = np.concatenate([c, c[:, -2:0:-1]], axis=1)
    return np.maximum(np.fft.rfft(row, axis=1).real, 0.0)


def gaussian_records(eigenvalues, n: int, rng: np.random.Generator) -> np.ndarray:
    """Stationary Gaussian records of length ``n`` with the circulant's covariance, shape (S, n).

    ``x = irfft(sqrt(eig) rfft(eps))`` on ``2N`` points (``eps`` white, unit
    variance) has the circulant covariance; its first ``n <= N + 1`` samples
    have the embedded autocovariance exactly.
    """
    eig = np.atleast_2d(np.asarray(eigenvalues, dtype=float))
    m = 2 * (eig.shape[1] - 1)
    if n > m // 2 + 1:
        raise ValueError(f"records of {n} samples need an embedding of at least {2 * (n - 1)} points, got {m}")
    eps = rng.standard_normal((eig.shape[0], m))
    return np.fft.irfft(np.sqrt(eig) * np.fft.rfft(eps, axis=1), n=m, axis=1)[:, :n]


def tapered_periodograms(records, fraction: float | None = None) -> np.ndarray:
    """The likelihood's tapered periodogram of each row (mean removed per row), bins ``1 .. n//2 - 1``.

    Row by row equal to :func:`vida_bayes.fit.likelihood.tapered_power` (tested).
    """
    y = np.atleast_2d(np.asarray(records, dtype=float))
    n = y.shape[1]
    w = taper(n, TAPER_FRACTION if fraction is None else fraction)
    Y = np.fft.rfft((y - y.mean(axis=1, keepdims=True)) * w, axis=1)[:, 1 : n // 2] / n
    return Y.real**2 + Y.imag**2


def _standardised(zo, zr):
    """``(zo - mu) / sd`` and ``(zr - mu) / sd`` with the replicates' ``mu``, ``sd`` per column."""
    mu = zr.mean(axis=0)
    sd = np.maximum(zr.std(axis=0, ddof=1), 1e-12)
    return (zo - mu) / sd, (zr - mu) / sd


def _tail(reference, values) -> np.ndarray:
    """Fraction of ``reference`` at or above each of ``values`` (small: extreme)."""
    ref = np.sort(reference)
    return 1.0 - np.searchsorted(ref, values, side="left") / len(ref)


def posterior_predictive_check(power, lam, replicates, freq, alpha: float = MISFIT_ALPHA,
                               n_bands: int = N_BANDS, min_bins: int = MIN_BAND_BINS, band_bins=None,
                               statistics=STATISTICS) -> CriticismResult:
    """The check on arrays: the data's periodogram, the draws' expectations and replicates.

    Parameters
    ----------
    power : ndarray, shape (M,)
        The data's tapered periodogram (signal²).
    lam : ndarray, shape (S, M)
        Its expectation under each posterior draw (the likelihood's ``lambda_k(theta_s)``).
    replicates : ndarray, shape (S, M)
        One replicated periodogram per draw, drawn from the model at that draw.
    freq : ndarray, shape (M,)
        The bins' frequencies (Hz).
    alpha : float
        Flag a misfit when the combined p-value is below it.
    n_bands, min_bins : int
        See :func:`frequency_bands`.
    band_bins : (int, int), optional
        ``[start, stop)`` of the bins the band statistics use (the signal's band, see
        :func:`signal_bins`); ``None``: all.  ``cvm`` always uses every bin.

    Returns
    -------
    CriticismResult
    """
    power = np.asarray(power, dtype=float)
    lam = np.atleast_2d(np.asarray(lam, dtype=float))
    replicates = np.atleast_2d(np.asarray(replicates, dtype=float))
    S = lam.shape[0]
    if replicates.shape != lam.shape or power.shape != lam.shape[1:]:
        raise ValueError(f"shapes: power {power.shape}, lam {lam.shape}, replicates {replicates.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        obs = power[None, :] / lam
        rep = replicates / lam
    a, b = (0, len(power)) if band_bins is None else (int(band_bins[0]), int(band_bins[1]))
    bands = _band_discrepancies(obs[:, a:b], rep[:, a:b], np.asarray(freq, dtype=float)[a:b], n_bands, min_bins)
    t_obs, t_rep = (_discrepancies(r, a, b, bands[f"max_{w}"], bands[f"sq_{w}"]) for r, w in ((obs, "obs"), (rep, "rep")))
    p_values = {k: float(np.mean(t_rep[k] >= t_obs[k])) for k in CANDIDATES}
    tail_obs = np.min([_tail(t_rep[k], t_obs[k]) for k in statistics], axis=0)
    tail_rep = np.min([_tail(t_rep[k], t_rep[k]) for k in statistics], axis=0)
    p = float(np.mean(tail_rep <= tail_obs))
    with np.errstate(invalid="ignore"):
        residuals = power / np.median(lam, axis=0)
    stats = {k: {"observed_median": float(np.median(t_obs[k])),
                 "replicated_q05": float(np.quantile(t_rep[k], 0.05)),
                 "replicated_q95": float(np.quantile(t_rep[k], 0.95))} for k in CANDIDATES}
    zo, zr = bands["zo"], bands["zr"]
    return CriticismResult(
        p_value=p, p_values=p_values, alpha=float(alpha), freq_hz=np.asarray(freq, dtype=float), residuals=residuals,
        replicate_residuals=rep[0], band_edges_hz=bands["edges"], band_ratio=np.exp(np.median(zo, axis=0)),
        band_replicate_q05=np.exp(np.quantile(zr, 0.05, axis=0)), band_replicate_q95=np.exp(np.quantile(zr, 0.95, axis=0)),
        n_draws=S, statistics=stats, scan_edges_hz=bands["scan_edges"], scan_ratio=np.exp(np.median(bands["scan_obs"], axis=0)),
        scan_deviation=np.median(bands["scan_dev"], axis=0),
    )


def _discrepancies(ratio, a, b, band_max, band_sq) -> dict:
    """Every discrepancy (:data:`CANDIDATES`) of the residuals ``ratio`` (S, M), the band ones given; non-finite
    ones (``lambda = 0`` somewhere) as extreme as can be."""
    t = {"band_max": band_max, "band_sq": band_sq, "cvm": cvm_exponential(ratio),
         "freq_corr": frequency_correlation(ratio[:, a:b])}
    return {k: np.where(np.isfinite(v), v, np.inf) for k, v in t.items()}


def _band_discrepancies(obs, rep, freq, n_bands, min_bins) -> dict:
    """``band_max`` (the scan over :data:`BAND_SCALES`) and ``band_sq`` (``n_bands``) of the residuals (S, M) at ``freq``.

    Also the ``n_bands`` bands' log means (``zo``, ``zr``) and edges, and the scan's bands (edges, the data's
    log means and standardised deviations), for the figure and the warning.
    """
    starts, edges = frequency_bands(freq, n_bands, min_bins)
    zo, zr = band_log_means(obs, starts), band_log_means(rep, starts)
    do, dr = _standardised(zo, zr)
    # the scan: every band of every scale, standardised alike
    scan = [frequency_bands(freq, nb, min_bins) for nb in sorted(set(BAND_SCALES) | {n_bands})]
    scan_obs = np.concatenate([band_log_means(obs, st) for st, _ in scan], axis=1)
    so, sr = _standardised(scan_obs, np.concatenate([band_log_means(rep, st) for st, _ in scan], axis=1))
    return {"max_obs": np.max(np.abs(so), axis=1), "max_rep": np.max(np.abs(sr), axis=1),
            "sq_obs": np.mean(do**2, axis=1), "sq_rep": np.mean(dr**2, axis=1), "zo": zo, "zr": zr, "edges": edges,
            "scan_edges": np.concatenate([np.stack([e[:-1], e[1:]], axis=1) for _, e in scan]), "scan_obs": scan_obs,
            "scan_dev": so}


# -- the adapter: a fit's model and draws -----------------------------------------------------------
# The only code here that reads the fit's model: its periodogram (``power``, ``spectrum.freq``), its
# expected periodogram for draws (``expected_power``), its likelihood's bin weights, and the signal's
# autocovariance (the debiased kind's ``autocovariance_at``, with the model's phenomenon gain).

_CHUNK = 100


def _expected_and_replicates(model, theta, rng: np.random.Generator):
    """``(lambda (S, M), force part (S, M), replicated periodograms (S, M))`` of the model at the draws.

    ``lambda`` is the fit's own likelihood's; each replicate is the tapered periodogram of a Gaussian
    record with the exact autocovariance of the debiased kind on the same record (the fit's own, or a new
    one: the fit's model is left as it was) plus white noise of the draw's ``sigma_noise``.

    The replicates are made :data:`_CHUNK` draws at a time, so that a long record holds a few
    hundred ``2N``-point records at once and not one per draw; the random stream is the one of a
    single pass (the draws' white sequences first, then their noise), whatever the chunk size.
    """
    exact = debiased_kind(model.likelihood)
    n, s = model.n, len(theta)
    m = 2 * n  # gaussian_records' embedding of the autocovariance at lags 0..N: 2N white samples a draw
    # the noise comes after every draw's white sequence in the stream: skip over those to it
    white = np.random.Generator(type(rng.bit_generator)())
    white.bit_generator.state = rng.bit_generator.state
    for i in range(0, s, _CHUNK):
        rng.standard_normal((min(_CHUNK, s - i), m))
    lam, force, reps = [], [], []
    for i in range(0, s, _CHUNK):
        chunk = theta[i : i + _CHUNK]
        expected, force_part = model.expected_power(chunk)
        eig = circulant_eigenvalues(exact.autocovariance_at(chunk, model.log_gain))
        x = gaussian_records(eig, n, white)
        x += np.exp(chunk[:, 2])[:, None] * rng.standard_normal(x.shape)
        lam.append(expected)
        force.append(force_part)
        reps.append(tapered_periodograms(x))
    return np.concatenate(lam), np.concatenate(force), np.concatenate(reps)


def criticise_fit(result, n_draws: int = N_DRAWS, seed: int | None = None, alpha: float = MISFIT_ALPHA,
                  statistics=STATISTICS) -> CriticismResult:
    """:func:`posterior_predictive_check` of a :class:`~vida_bayes.fit.run.FitResult`'s posterior draws.

    ``n_draws`` draws are picked from the posterior (with replacement only if
    it holds fewer), each gets one replicated periodogram; ``seed`` (default:
    the fit's) seeds ``SeedSequence([seed, CRITICISM_STREAM])``.
    """
    model = result.model
    flat = result.flat_theta()
    rng = np.random.default_rng(np.random.SeedSequence([int(result.seed if seed is None else seed), CRITICISM_STREAM]))
    pick = rng.choice(len(flat), size=n_draws, replace=len(flat) < n_draws)
    theta = flat[pick]
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        lam, force, reps = _expected_and_replicates(model, theta, rng)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.median(force / lam, axis=0)
    return posterior_predictive_check(model.power, lam, reps, model.spectrum.freq, alpha, band_bins=signal_bins(share),
                                      statistics=statistics)


def signal_bins(share, threshold: float = SIGNAL_SHARE, min_bins: int = 4 * MIN_BAND_BINS):
    """``[start, stop)`` from the first to the last bin where the signal's share of ``lambda`` is at least ``threshold``.

    Above it the bins hold tracking noise only: they test the noise model (which
    ``cvm`` does over all bins) but dilute the band statistics' search for a
    misfit of the oscillator and its force.  ``None`` (all bins) when fewer than
    ``min_bins`` bins would remain.
    """
    idx = np.flatnonzero(np.asarray(share) >= threshold)
    if idx.size == 0 or idx[-1] + 1 - idx[0] < min_bins:
        return None
    return int(idx[0]), int(idx[-1]) + 1


def plot_criticism(crit: CriticismResult, fig=None):
    """The check's figure (:func:`draw_criticism`) on a new matplotlib figure (or ``fig``); returns the figure."""
    import matplotlib.pyplot as plt

    fig = fig or plt.figure(figsize=(9, 3.4))
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    draw_criticism(crit, ax1, ax2)
    fig.tight_layout()
    return fig


def draw_criticism(crit: CriticismResult, ax_freq, ax_qq) -> None:
    """Residuals against frequency with the bands (``ax_freq``), and their distribution against Exp(1) (``ax_qq``).

    Left: ``I_k / lambda_k`` (points, log scales), the data's band means (line)
    and the replicates' 90 % range of the band means (shaded); right: the
    residuals' quantiles against ``Exp(1)``'s, with one replicate's for
    comparison (what the model expects).
    """
    ax1, ax2 = ax_freq, ax_qq
    f = crit.freq_hz
    ax1.loglog(f, crit.residuals, ".", ms=2, color="0.55", label="I / λ (posterior median λ)")
    e = crit.band_edges_hz
    ax1.fill_between(np.repeat(e, 2)[1:-1], np.repeat(crit.band_replicate_q05, 2), np.repeat(crit.band_replicate_q95, 2),
                     color="C0", alpha=0.25, label="band mean, replicates 5–95 %")
    ax1.step(e, np.append(crit.band_ratio, crit.band_ratio[-1]), where="post", color="C3", label="band mean, data")
    ax1.axhline(1.0, color="k", lw=0.6)
    ax1.set_xlabel("frequency (Hz)")
    ax1.set_ylabel("standardised residual I / λ")
    ax1.set_title(f"posterior predictive check: {crit.p_text()}", fontsize=9)
    ax1.legend(fontsize=7, loc="lower left")
    m = len(crit.residuals)
    q = -np.log1p(-(np.arange(1, m + 1) - 0.5) / m)
    ax2.plot(q, np.sort(crit.replicate_residuals), color="C0", lw=1, label="one replicate")
    ax2.plot(q, np.sort(crit.residuals), color="C3", lw=1, label="data")
    top = max(q[-1], 1.0)
    ax2.plot([0, top], [0, top], color="k", lw=0.6)
    ax2.set_xlabel("Exp(1) quantile")
    ax2.set_ylabel("residual quantile")
    ax2.legend(fontsize=7)


# -- comparing models of the same record -----------------------------------------------------------------

def pointwise_whittle(power, lam, weights=None) -> np.ndarray:
    """Each bin's (weighted) Whittle log-likelihood term ``-w_k (ln lambda_k + I_k / lambda_k)``, shape (S, M).

    ``weights``: the fit's bin weights (``[likelihood] bin_weights``), ``None`` for 1.
    """
    lam = np.atleast_2d(np.asarray(lam, dtype=float))
    w = 1.0 if weights is None else np.asarray(weights, dtype=float)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = -w * (np.log(lam) + np.asarray(power, dtype=float)[None, :] / lam)
    return np.where(np.isfinite(out), out, -np.inf)


def loo_over_bins(result, n_draws: int = N_DRAWS, seed: int | None = None):
    """PSIS-LOO (ArviZ) over the periodogram's bins of a fit: its expected log predictive density.

    Each bin's Whittle term is one "observation" (weighted as the fit weights
    it, so a block of correlated bins counts about once).  Two fits of the
    same record (the same bins) with different models can then be compared by
    :func:`compare_models`.
    """
    import arviz as az

    model = result.model
    flat = result.flat_theta()
    rng = np.random.default_rng(np.random.SeedSequence([int(result.seed if seed is None else seed), CRITICISM_STREAM, 1]))
    theta = flat[rng.choice(len(flat), size=n_draws, replace=len(flat) < n_draws)]
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        lam = np.concatenate([model.expected_power(theta[i : i + _CHUNK])[0] for i in range(0, len(theta), _CHUNK)])
    weights = getattr(model.likelihood, "weights", None)  # the correlation-weighted kind's
    ll = pointwise_whittle(model.power, lam, weights)
    idata = az.from_dict(log_likelihood={"periodogram": ll[None, :, :]})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ArviZ's Pareto-k warnings are in the returned table
        return az.loo(idata, pointwise=True, reff=1.0)  # draws picked from a thinned chain: ~independent


def compare_models(results: dict):
    """ArviZ's comparison table (``az.compare``) of fits of the same record, keyed by model name.

    Returns the table (a pandas DataFrame: ``elpd_loo``, ``elpd_diff``, ``dse``,
    ``weight``...), best first.  Raises ``ValueError`` if the fits' records differ.
    """
    import warnings

    import arviz as az

    ys = [r.model.y for r in results.values()]
    if any(len(y) != len(ys[0]) or not np.array_equal(y, ys[0]) for y in ys[1:]):
        raise ValueError("compare_models needs fits of the same record")
    loos = {name: loo_over_bins(r) for name, r in results.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return az.compare(loos)
