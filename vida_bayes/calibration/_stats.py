"""Uniformity of SBC ranks and coverage of central intervals: pure numpy/scipy on arrays."""
from __future__ import annotations

import numpy as np

# scipy.stats is imported inside the functions: it takes ~0.5 s, and every `vida` command
# (through the parser) imports this module

#: Central interval probabilities checked for coverage.
LEVELS = (0.5, 0.8, 0.9, 0.95)


def uniformity_test(pit) -> dict:
    """Test that randomised PIT values are Uniform(0, 1).

    The headline p-value is the two-sided Kolmogorov–Smirnov test of the
    PIT values ``(rank + V) / (L + 1)`` (exactly uniform for a calibrated
    posterior, whatever ``L``).  A chi-square test on ``B`` equal bins
    (``B = clip(n // 10, 4, 20)``, at least ~5 expected per bin) is given
    beside it; it is more sensitive to a U shape (over-confidence).

    Returns
    -------
    dict with ``ks_p``, ``ks_stat``, ``chi2_p``, ``chi2_stat``, ``bins``, ``n``.
    """
    from scipy import stats

    u = np.asarray(pit, float)
    n = len(u)
    if n == 0:
        return {"ks_p": None, "ks_stat": None, "chi2_p": None, "chi2_stat": None, "bins": 0, "n": 0}
    ks = stats.kstest(u, "uniform")
    bins = int(np.clip(n // 10, 4, 20))
    counts, _ = np.histogram(u, bins=bins, range=(0, 1))
    chi = stats.chisquare(counts)
    return {
        "ks_p": float(ks.pvalue),
        "ks_stat": float(ks.statistic),
        "chi2_p": float(chi.pvalue),
        "chi2_stat": float(chi.statistic),
        "bins": bins,
        "n": n,
    }


def acceptance_interval(n: int, p: float, prob: float = 0.99) -> tuple[float, float]:
    """Central binomial interval of the observed fraction when the true rate is ``p`` (n trials)."""
    from scipy import stats

    a = (1 - prob) / 2
    return float(stats.binom.ppf(a, n, p) / n), float(stats.binom.ppf(1 - a, n, p) / n)


def clopper_pearson(k: int, n: int, prob: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a binomial rate from ``k`` successes in ``n``."""
    from scipy import stats

    a = (1 - prob) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def coverage_table(covered: dict) -> dict:
    """Observed coverage per nominal level.

    Parameters
    ----------
    covered : dict of level (str) -> array of bool

    Returns
    -------
    dict of level -> ``{"observed", "k", "n", "ci95": [lo, hi] (Clopper–Pearson),
    "accept99": [lo, hi] (99 % binomial interval around the nominal rate), "ok"}``.
    """
    out = {}
    for level, flags in covered.items():
        flags = np.asarray(flags, bool)
        n, k = len(flags), int(flags.sum())
        if n == 0:
            out[level] = {"observed": None, "k": 0, "n": 0, "ci95": [None, None], "accept99": [None, None], "ok": None}
            continue
        acc = acceptance_interval(n, float(level))
        obs = k / n
        out[level] = {
            "observed": obs,
            "k": k,
            "n": n,
            "ci95": list(clopper_pearson(k, n)),
            "accept99": list(acc),
            "ok": bool(acc[0] <= obs <= acc[1]),
        }
    return out


def rank_shape(pit) -> str:
    """A plain-words reading of a PIT sample: which way it departs from uniform, if it does.

    ``truth above the posterior`` (ranks piled high: the posterior is biased
    low), ``truth below the posterior`` (biased high), ``U shape``
    (over-confident: intervals too narrow), ``hump`` (under-confident).
    """
    u = np.asarray(pit, float)
    if len(u) == 0:
        return "no data"
    mean = float(u.mean())
    outer = float(np.mean((u < 0.1) | (u > 0.9)))
    n = len(u)
    se_mean = np.sqrt(1 / 12 / n)
    se_outer = np.sqrt(0.2 * 0.8 / n)
    words = []
    if mean > 0.5 + 2.5 * se_mean:
        words.append(f"ranks piled high (mean PIT {mean:.2f}): truth above the posterior, the posterior is biased low")
    elif mean < 0.5 - 2.5 * se_mean:
        words.append(f"ranks piled low (mean PIT {mean:.2f}): truth below the posterior, the posterior is biased high")
    if outer > 0.2 + 2.5 * se_outer:
        words.append(f"U shape ({outer:.0%} of ranks in the outer 20 %): over-confident, intervals too narrow")
    elif outer < 0.2 - 2.5 * se_outer:
        words.append(f"hump ({outer:.0%} of ranks in the outer 20 %): under-confident, intervals too wide")
    return "; ".join(words) or "no clear departure"


def summarise(records: list[dict], names: list[str]) -> dict:
    """Per-parameter uniformity and coverage from the ``ok`` simulation records."""
    ok = [r for r in records if r.get("status") == "ok"]
    out = {}
    for name in names:
        pit = np.array([r["parameters"][name]["pit"] for r in ok])
        cov = {str(lv): [r["parameters"][name]["covered"][str(lv)] for r in ok] for lv in LEVELS}
        test = uniformity_test(pit)
        table = coverage_table(cov)
        out[name] = {
            "uniformity_p": test["ks_p"],
            "coverage": {lv: table[lv]["observed"] for lv in table},
            "uniformity": test,
            "coverage_detail": table,
            "shape": rank_shape(pit),
        }
    return out
