"""Benchmarks of the foundation (issue 2). Each part compares against a reference in the same run.

    python benchmarks/bench_fit.py likelihood   # cost per walker-evaluation vs celerite2's SHOTerm GP
    python benchmarks/bench_fit.py fit          # wall time and ESS/s of `vida fit` vs celerite2 + emcee
    python benchmarks/bench_fit.py scaling      # per-step cost for N = 1800, 18000, 180000
    python benchmarks/bench_fit.py accuracy [--sims 50]   # posterior vs the paper's estimator
    python benchmarks/bench_fit.py medians [--records 8]  # omega0, gamma medians vs celerite2 + emcee, several records
    python benchmarks/bench_fit.py boat         # the boat cards' likelihood and fit vs the wave gain's plain formulas

Each writes reports/bench_fit_<part>.md (merged into reports/benchmarks.md).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
warnings.simplefilter("ignore")

from vida_bayes.cards import load_card  # noqa: E402
from vida_bayes.fit.likelihood import DebiasedWhittle  # noqa: E402
from vida_bayes.fit.model import OscillatorModel  # noqa: E402
from vida_bayes.simulate import red_psd, simulate_oscillator, white_psd  # noqa: E402

FPS = 30.0


def _write(part, text):
    path = ROOT / "reports" / f"bench_fit_{part}.md"
    cmd = "python benchmarks/bench_fit.py " + " ".join(sys.argv[1:])
    path.write_text(f"<!-- produced by: {cmd} -->\n" + text + f"\n\nCommand: `{cmd}` ({time.strftime('%Y-%m-%d')}, 2-core machine)\n")
    print(text)


def _celerite_loglike(y, dt, sigma):
    import celerite2
    from celerite2 import terms

    t = np.arange(len(y)) * dt

    def ll(log_s0, log_w0, log_q, log_sig):
        term = terms.SHOTerm(S0=np.exp(log_s0), w0=np.exp(log_w0), Q=np.exp(log_q))
        gp = celerite2.GaussianProcess(term, mean=float(np.mean(y)))
        gp.compute(t, diag=np.exp(2 * log_sig), quiet=True)
        return gp.log_likelihood(y)

    return ll


def _celerite_emcee(r, seed=0):
    """celerite2's SHOTerm GP + emcee (stretch move, 32 walkers × 3000 steps) on the record ``r``.

    Returns ``(omega0, gamma, sigma_noise, wall_s, tau)``: the chains after a burn-in of 3 tau
    (steps, walkers), the wall time from the import of celerite2 to the chain, and the largest tau.
    """
    t0 = time.perf_counter()
    import celerite2  # noqa: F401
    import emcee

    ll = _celerite_loglike(r.y, 1 / FPS, 0.05)

    def logp(p):
        log_s0, log_w0, log_q, log_sig = p
        if not (-10 < log_s0 < 20 and np.log(0.9) < log_w0 < np.log(38) and np.log(1.6) < log_q < np.log(50) and -6 < log_sig < 1.1):
            return -np.inf
        v = ll(*p)
        return v if np.isfinite(v) else -np.inf

    rng = np.random.default_rng(seed)
    p0 = np.array([3.0, np.log(5.0), np.log(6.0), np.log(0.05)]) + 1e-3 * rng.standard_normal((32, 4))
    sampler = emcee.EnsembleSampler(32, 4, logp)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(p0, 3000, progress=False)
    tau = float(np.max(sampler.get_autocorr_time(tol=0)))
    chain = sampler.get_chain(discard=int(3 * tau))
    wall = time.perf_counter() - t0
    w0 = np.exp(chain[:, :, 1])
    return w0, w0 / np.exp(chain[:, :, 2]), np.exp(chain[:, :, 3]), wall, tau


def _per_call(f, reps, rounds=5):
    """Median over ``rounds`` of the mean time of ``reps`` calls of ``f`` (s), after a warm-up round."""
    f()
    times = []
    for _ in range(rounds + 1):
        t0 = time.perf_counter()
        for _ in range(reps):
            f()
        times.append((time.perf_counter() - t0) / reps)
    return float(np.median(times[1:]))


def likelihood():
    from threadpoolctl import threadpool_limits

    card = load_card("generic_oscillator")
    r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), 60, FPS, 0.05, rng=1)
    model = OscillatorModel(r.y, 1 / FPS, card)
    debiased = model.with_likelihood(DebiasedWhittle(model.record))
    w = 24
    theta = model.sample_prior(np.random.default_rng(0), w)
    ll = _celerite_loglike(r.y, 1 / FPS, 0.05)
    state = {"i": 0}

    def celerite_call():
        state["i"] += 1
        ll(2.0, np.log(5.0) + 1e-6 * state["i"], np.log(6.0), np.log(0.05))

    # as `vida fit` runs (one BLAS thread: the arrays are small); warm-up round excluded; the three
    # are timed in turn, three times, and each figure is the median (the machine is shared)
    with threadpool_limits(limits=1, user_api="blas"):
        runs = [(_per_call(lambda: model(theta), 400) / w, _per_call(lambda: debiased(theta), 100) / w,
                 _per_call(lambda: model.log_likelihood(theta), 400) / w,
                 _per_call(lambda: debiased.log_likelihood(theta), 100) / w,
                 _per_call(celerite_call, 300)) for _ in range(3)]
    whittle, deb, whittle_ll, deb_ll, cel = np.median(np.array(runs), axis=0)
    _write(
        "likelihood",
        "Cost per walker-evaluation (24 walkers, N = 1800) of the likelihood alone and of the log posterior\n"
        "(the prior and the parameter transform included: what the sampler calls), against one evaluation of\n"
        "celerite2's SHOTerm GP likelihood on the same record, in the same run.\n\n"
        "| N | likelihood | vida_bayes likelihood (per walker-evaluation) | ratio | vida_bayes log posterior | ratio "
        "| celerite2 SHOTerm GP (per evaluation) |\n"
        "|---|---|---|---|---|---|---|\n"
        f"| 1800 | tapered Whittle | {whittle_ll * 1e6:.1f} µs | {cel / whittle_ll:.1f}× | {whittle * 1e6:.1f} µs "
        f"| {cel / whittle:.1f}× | {cel * 1e6:.0f} µs |\n"
        f"| 1800 | debiased Whittle | {deb_ll * 1e6:.1f} µs | {cel / deb_ll:.1f}× | {deb * 1e6:.1f} µs "
        f"| {cel / deb:.1f}× | {cel * 1e6:.0f} µs |",
    )


def _ess_min(idata_or_arrays):
    import arviz as az

    return min(float(az.ess(np.asarray(a), method="bulk")) for a in idata_or_arrays)


def _vida_fit(r, tmp, rep):
    """``vida fit`` on the record ``r`` as a user runs it; ``(wall s, fit folder)``."""
    tracks = tmp / "tracks.csv"
    if not tracks.exists():
        tracks.write_text("t,x0\n" + "\n".join(f"{t:.12g},{v:.9g}" for t, v in zip(r.t, r.y)) + "\n")
    t0 = time.perf_counter()
    subprocess.run([str(ROOT / ".venv/bin/vida"), "fit", str(tracks), "--out", str(tmp / f"fit{rep}"),
                    "--seed", str(rep), "--no-progress"], check=True, capture_output=True)
    return time.perf_counter() - t0, tmp / f"fit{rep}"


def _all_parameters(folder):
    """Smallest bulk ESS and largest R-hat over every sampled parameter (the knots included) in posterior.nc."""
    import arviz as az

    post = az.from_netcdf(folder / "posterior.nc").posterior
    names = ["omega0", "gamma", "sigma_noise", "log_force_psd"]
    ess = az.ess(post[names], method="bulk")
    rhat = az.rhat(post[names])
    return min(float(ess[k].min()) for k in names), max(float(rhat[k].max()) for k in names)


def fit():
    import arviz as az

    # the record: one mode, a red force spectrum, 60 s at 30 fps
    red = simulate_oscillator(2 * np.pi * 0.8, 2 * 0.05 * 2 * np.pi * 0.8, red_psd(2000.0, 0.3, 5 / 3), 60, FPS, 0.05, rng=12)
    tmp_red = Path(tempfile.mkdtemp())
    red_rows = []
    for rep in range(3):
        wall, folder = _vida_fit(red, tmp_red, rep)
        red_rows.append((wall, *_all_parameters(folder)))
    r = simulate_oscillator(2 * np.pi * 0.8, 0.4, white_psd(300.0), 60, FPS, 0.05, rng=5)
    tmp = Path(tempfile.mkdtemp())
    rows = []
    for rep in range(3):
        wall, _ = _vida_fit(r, tmp, rep)
        s = json.loads((tmp / f"fit{rep}" / "summary.json").read_text())
        ess = min(s["parameters"][k]["ess_bulk"] for k in ("omega0", "gamma", "sigma_noise"))
        rhat = max(s["parameters"][k]["r_hat"] for k in ("omega0", "gamma", "sigma_noise"))
        rows.append((wall, ess, rhat, s["parameters"]["omega0"]["q50"], s["parameters"]["omega0"]["sd"],
                     s["parameters"]["gamma"]["q50"], s["parameters"]["gamma"]["sd"]))
    # reference: celerite2 + emcee (stretch move, 32 walkers, 4 parameters), burn-in included
    w0, gam, sig, wall_c, tau = _celerite_emcee(r)
    ess_c = min(float(az.ess(np.swapaxes(a, 0, 1), method="bulk")) for a in (w0, gam, sig))
    rhat_c = max(float(az.rhat(np.swapaxes(a, 0, 1))) for a in (w0, gam, sig))
    ours = np.array(rows)
    ess_s = ours[:, 1] / ours[:, 0]
    text = (
        "Red-force record (f0 0.8 Hz, ζ 0.05, σ_noise 0.05 px, N = 1800): target every parameter r_hat ≤ 1.01,\n"
        "ess_bulk ≥ 400, ≤ 10 s wall.\n\n"
        "| run | wall (s, process start to summary.json) | min bulk ESS, every sampled parameter | max r_hat, every sampled parameter |\n|---|---|---|---|\n"
        + "\n".join(f"| vida fit seed {i} | {w:.1f} | {e:.0f} | {rh:.3f} |" for i, (w, e, rh) in enumerate(red_rows))
        + "\n\nWhite-force record (f0 0.8 Hz, γ 0.4 1/s, σ_noise 0.05 px), against celerite2 + emcee on the same data:\n\n"
        "| run | wall (s, process start to summary.json) | min bulk ESS (omega0, gamma, sigma_noise) | max r_hat | ESS/s | ESS/s ratio |\n|---|---|---|---|---|---|\n"
        + "\n".join(f"| vida fit seed {i} | {w:.1f} | {e:.0f} | {rh:.3f} | {e / w:.0f} | {e / w / (ess_c / wall_c):.1f}× |"
                    for i, (w, e, rh, *_) in enumerate(rows))
        + f"\n| celerite2 + emcee, 32 walkers × 3000 steps (tau {tau:.0f}) | {wall_c:.1f} | {ess_c:.0f} | {rhat_c:.3f} | {ess_c / wall_c:.0f} | 1 |\n\n"
        f"ESS per second, vida fit / celerite2+emcee: {np.min(ess_s) / (ess_c / wall_c):.1f}× in the slowest of the 3 vida "
        f"fits, {np.median(ess_s) / (ess_c / wall_c):.1f}× their median (1-min load {os.getloadavg()[0]:.1f} at the end).\n\n"
        "Posterior medians on this white-force record (both models are right here):\n\n"
        f"| quantity | vida fit median ± sd | celerite2+emcee median ± sd | difference in posterior sd |\n|---|---|---|---|\n"
        f"| omega0 | {ours[0, 3]:.4f} ± {ours[0, 4]:.4f} | {np.median(w0):.4f} ± {np.std(w0):.4f} | {(ours[0, 3] - np.median(w0)) / np.std(w0):+.2f} |\n"
        f"| gamma | {ours[0, 5]:.4f} ± {ours[0, 6]:.4f} | {np.median(gam):.4f} ± {np.std(gam):.4f} | {(ours[0, 5] - np.median(gam)) / np.std(gam):+.2f} |"
    )
    _write("fit", text)


def scaling():
    from vida_bayes.fit.sampler import run_emcee
    import dataclasses

    card = load_card("generic_oscillator")
    rows = []
    for n in (1800, 18000, 180000):
        r = simulate_oscillator(5.0, 0.4, red_psd(2000.0, 0.3, 5 / 3), n / FPS, FPS, 0.05, rng=2)
        c = dataclasses.replace(card, n_knots=8)
        model = OscillatorModel(r.y, 1 / FPS, c)
        th = model.sample_prior(np.random.default_rng(0), 24)
        t0 = time.perf_counter()
        reps = max(3, 2000 // (n // 1800))
        for _ in range(reps):
            model(th)
        per_eval = (time.perf_counter() - t0) / reps
        rows.append((n, per_eval))
    base = rows[0][1]
    _write(
        "scaling",
        "| N | log-posterior cost, 24 walkers | relative to N = 1800 | N ratio |\n|---|---|---|---|\n"
        + "\n".join(f"| {n} | {c * 1e3:.2f} ms | {c / base:.1f}× | {n / 1800:.0f}× |" for n, c in rows)
        + "\n\nThe number of sampler steps does not grow with N (it is set by the autocorrelation time), so the fit time grows as this cost does.",
    )


def accuracy(n_sims=50):
    from vida_bayes.fit.run import fit_signal

    card = load_card("generic_oscillator")
    rng = np.random.default_rng(2026)
    rec = []
    t_start = time.perf_counter()
    for i in range(n_sims):
        zeta = float(np.exp(rng.uniform(np.log(0.01), np.log(0.1))))
        f0 = float(np.exp(rng.uniform(np.log(0.4), np.log(1.5))))
        omega0 = 2 * np.pi * f0
        corner = float(np.exp(rng.uniform(np.log(0.1), np.log(0.5))))
        r = simulate_oscillator(omega0, 2 * zeta * omega0, red_psd(2000.0, corner, 5 / 3), 60, FPS, 0.05, rng=10_000 + i)
        res = fit_signal(r.y, 1 / FPS, card, seed=i)
        p = res.physical()
        rec.append({
            "omega0": omega0, "gamma": 2 * zeta * omega0, "zeta": zeta,
            "paper_omega0": res.paper.omega0, "paper_gamma": res.paper.gamma,
            "q": {k: np.percentile(p[k], [5, 50, 95]).tolist() for k in ("omega0", "gamma", "zeta")},
            "sd_zeta": float(np.std(p["zeta"])), "cycles": f0 * 60.0, "gamma_T": 2 * zeta * omega0 * 60.0,
        })
        print(f"{i + 1}/{n_sims} {time.perf_counter() - t_start:.0f}s", file=sys.stderr)
    def rrmse(est, tru):
        est, tru = np.asarray(est), np.asarray(tru)
        return float(np.sqrt(np.mean(((est - tru) / tru) ** 2)))
    out = {}
    for k in ("omega0", "gamma"):
        tru = [r[k] for r in rec]
        # the record's information: RMS of the posterior sd (the 90 % width / 3.29), relative to the truth;
        # a calibrated posterior's median cannot have an RMSE far below it
        info = float(np.sqrt(np.mean([((r["q"][k][2] - r["q"][k][0]) / 3.29 / r[k]) ** 2 for r in rec])))
        out[k] = (rrmse([r["q"][k][1] for r in rec], tru), rrmse([r[f"paper_{k}"] for r in rec], tru),
                  float(np.mean([r["q"][k][0] <= r[k] <= r["q"][k][2] for r in rec])), info)
    cov_z = float(np.mean([r["q"]["zeta"][0] <= r["zeta"] <= r["q"]["zeta"][2] for r in rec]))
    # Au (2014): c.o.v.(zeta) ~ sqrt(1 / (2 pi zeta N_c)) where damping is identifiable (gamma T >= 10)
    au = [(r["sd_zeta"] / r["zeta"]) / np.sqrt(1 / (2 * np.pi * r["zeta"] * r["cycles"])) for r in rec if r["gamma_T"] >= 10]
    text = (
        f"{n_sims} simulated red-force records (zeta log-uniform 0.01–0.1, f0 log-uniform 0.4–1.5 Hz, 60 s at 30 fps, "
        f"sigma_noise 0.05 px), fitted with the generic card's settings; total {time.perf_counter() - t_start:.0f} s.\n\n"
        "| quantity | posterior median rel. RMSE | paper estimator rel. RMSE | ratio (paper / posterior) | 90 % interval coverage "
        "| RMS posterior sd, relative (the records' information) | paper RMSE / RMS posterior sd (about what a calibrated posterior's median reaches: its RMSE is about its sd) |\n"
        "|---|---|---|---|---|---|---|\n"
        + "\n".join(f"| {k} | {a:.3f} | {b:.3f} | {b / a:.1f}× | {c:.2f} | {i:.3f} | {b / i:.1f}× |" for k, (a, b, c, i) in out.items())
        + f"\n| zeta | | | | {cov_z:.2f} | | |\n\n"
        f"Au's uncertainty law, on the {len(au)} records with gamma × duration ≥ 10: posterior c.o.v.(zeta) / (1/(2π ζ N_c))^½ "
        f"median {np.median(au):.2f}, range {np.min(au):.2f}–{np.max(au):.2f}." if au else "no record with gamma T >= 10"
    )
    (ROOT / "reports" / "bench_fit_accuracy.json").write_text(json.dumps(rec, indent=1))
    _write("accuracy", text)


def medians(n_records=8):
    """Posterior medians of omega0 and gamma, vida fit against celerite2 + emcee, over several white-force records.

    Both models are right on these records (a white force, white noise), so their posteriors should agree;
    one record's difference mixes any systematic one with that record's own (the two likelihoods weigh
    the data differently), which only several records separate.
    """
    from vida_bayes.fit.run import fit_signal

    card = load_card(ROOT / "models" / "generic_oscillator.toml")
    rows = []
    for rec in range(5, 5 + n_records):
        r = simulate_oscillator(2 * np.pi * 0.8, 0.4, white_psd(300.0), 60, FPS, 0.05, rng=rec)
        res = fit_signal(r.y, 1 / FPS, card, seed=0, progress=False)
        ours = {"omega0": np.exp(res.theta[..., 0]).ravel(), "gamma": np.exp(res.theta[..., 1]).ravel()}
        w0, gam, *_ = _celerite_emcee(r)
        ref = {"omega0": w0.ravel(), "gamma": gam.ravel()}
        rows.append({k: (np.median(ours[k]), np.median(ref[k]), np.std(ref[k]), np.std(ours[k])) for k in ours})
    diff = {k: np.array([(a - b) / c for a, b, c, _ in (row[k] for row in rows)]) for k in ("omega0", "gamma")}
    width = {k: np.array([d / c for _, _, c, d in (row[k] for row in rows)]) for k in ("omega0", "gamma")}
    text = (
        f"White-force records (f0 0.8 Hz, γ 0.4 1/s, σ_noise 0.05 px, 60 s at 30 fps; simulator seeds 5–{4 + n_records}), "
        "vida fit (generic card, seed 0) against celerite2 + emcee (32 walkers × 3000 steps) on each. "
        "Difference of the posterior medians in celerite2's posterior sd; sd ratio vida / celerite2.\n\n"
        "| record seed | omega0 difference | gamma difference | omega0 sd ratio | gamma sd ratio |\n|---|---|---|---|---|\n"
        + "\n".join(f"| {5 + i} | {diff['omega0'][i]:+.2f} | {diff['gamma'][i]:+.2f} | {width['omega0'][i]:.2f} | {width['gamma'][i]:.2f} |"
                    for i in range(n_records))
        + "\n\n"
        + "\n".join(f"{k}: mean difference {diff[k].mean():+.2f} sd (standard error {diff[k].std(ddof=1) / np.sqrt(n_records):.2f}), "
                    f"RMS {np.sqrt(np.mean(diff[k] ** 2)):.2f}, largest |difference| {np.abs(diff[k]).max():.2f}; "
                    f"within 0.3 sd on {int(np.sum(np.abs(diff[k]) <= 0.3))} of {n_records} records; "
                    f"expected RMS if vida's posterior holds a part of the GP's information, "
                    f"sqrt(mean(sd ratio² − 1)) = {np.sqrt(max(np.mean(width[k] ** 2 - 1), 0.0)):.2f}." for k in diff)
        + "\n\n(For nested information the medians' difference has variance about sd_vida² − sd_GP²: the free force "
        "spectrum and the Whittle likelihood cost information, so one record's difference is not expected to be "
        "below 0.3 sd; its mean over records is the check for a systematic shift.)"
    )
    _write("medians", text)


def _plain_wave_phenomenon(phenomenon):
    """A copy of a bound wave phenomenon whose gain uses the plain formulas (the reference).

    ``ln(T² + 1e-300)`` from :func:`~vida_bayes.phenomena.waves.hull_transfer` and JONSWAP written
    as its formula, each call allocating its arrays: the gain as it was before the fit's version.
    """
    import copy

    from vida_bayes.phenomena.waves import WavePhenomenon

    class PlainWaves(WavePhenomenon):
        def log_gain(self, model, theta, omega=None):
            theta = np.atleast_2d(theta)
            t = self.transfer(model, theta, omega=omega)
            gain = np.log(t * t + 1e-300)
            if self.spectrum == "jonswap":
                f = (model.spectrum.freq if omega is None else omega / (2 * np.pi))[None, :]
                hs = np.exp(theta[:, model.n_base + 2])[:, None]
                fp = 1.0 / np.exp(theta[:, model.n_base + 3])[:, None]
                g = self.peak_enhancement
                width = np.where(f <= fp, 0.07, 0.09)
                r = np.exp(-((f - fp) ** 2) / (2 * width**2 * fp**2))
                with np.errstate(divide="ignore", over="ignore"):
                    gain = gain + (np.log(5 / 16) + 2 * np.log(hs) + 4 * np.log(fp) - 5 * np.log(f)
                                   - 1.25 * (fp / f) ** 4 + r * np.log(g) + np.log(1 - 0.287 * np.log(g)))
            return gain, np.full(gain.shape[0], -np.inf)

    plain = copy.copy(phenomenon)
    plain.__class__ = PlainWaves
    return plain


def boat():
    """Pitch and roll cards: log-posterior cost per walker and one fit, against the plain gain, same run."""
    import copy
    import dataclasses

    from threadpoolctl import threadpool_limits

    from vida_bayes.calibration import simulation_seeds
    from vida_bayes.fit.run import fit_signal
    from vida_bayes.simulate import calibration_rest, truth_from_prior

    rows, fits = [], []
    for name in ("sailboat_pitch", "sailboat_roll"):
        card = load_card(name)
        sim_rng, _, _ = simulation_seeds(2025, 3)  # the calibration's simulation 3 (N = 1800: 180 s at 10 fps)
        kwargs, theta_true = truth_from_prior(card, 180.0, 10.0, sim_rng)
        r = simulate_oscillator(duration=180.0, fps=10.0, rng=sim_rng, **kwargs)
        rest = calibration_rest(card)
        ph = copy.copy(card.phenomenon).bind(r.y, 0.1, rest, {})
        fast = OscillatorModel(r.y, 0.1, card, phenomenon=ph)
        plain = OscillatorModel(r.y, 0.1, card, phenomenon=_plain_wave_phenomenon(ph))
        w = 24  # both cards use the debiased Whittle likelihood (the model sets it up from the card)
        theta = np.asarray(theta_true)[None, :] + 0.02 * np.random.default_rng(0).standard_normal((w, len(theta_true)))
        lp_fast, lp_plain = fast(theta), plain(theta)
        assert np.array_equal(np.isfinite(lp_fast), np.isfinite(lp_plain))
        fin = np.isfinite(lp_fast)
        diff = float(np.max(np.abs(lp_fast[fin] - lp_plain[fin])))
        with threadpool_limits(limits=1, user_api="blas"):
            runs = [(_per_call(lambda: fast(theta), 100) / w, _per_call(lambda: plain(theta), 100) / w) for _ in range(3)]
        t_fast, t_plain = np.median(np.array(runs), axis=0)
        rows.append(f"| {name} | {t_fast * 1e6:.0f} µs | {t_plain * 1e6:.0f} µs | {t_plain / t_fast:.2f}× | {diff:.1e} |")
        if name == "sailboat_pitch":
            plain_card = dataclasses.replace(card, phenomenon=_plain_wave_phenomenon(card.phenomenon))
            out = []
            for c in (card, plain_card):
                t0 = time.perf_counter()
                res = fit_signal(r.y, 0.1, c, seed=0, progress=False, rest=rest)
                out.append((time.perf_counter() - t0, res.run.n_steps))
            (tf, nf), (tp, n_p) = out
            fits.append(f"| {name} | {tf:.1f} s ({nf} steps, {tf / nf * 1e3:.2f} ms/step) | {tp:.1f} s ({n_p} steps, "
                        f"{tp / n_p * 1e3:.2f} ms/step) | {(tp / n_p) / (tf / nf):.2f}× per step |")
    _write(
        "boat",
        "The wave gain `ln |T|² G_eta` on the debiased kernel's fine grid (N + 1 = 1801 frequencies) is most of a boat\n"
        "card's log-posterior. The fit's version (`log_hull_transfer2`, JONSWAP with preallocated arrays) against the\n"
        "plain formulas (`hull_transfer`, JONSWAP as written, new arrays per call), in the same run, on the pitch and\n"
        "roll calibrations' simulation 3 (180 s at 10 fps), 24 walkers near the truth.\n\n"
        "| card | log-posterior per walker | with the plain gain | ratio | largest difference (nats) |\n|---|---|---|---|---|\n"
        + "\n".join(rows)
        + "\n\nOne fit (`fit_signal`, seed 0) of that pitch record with each; the chains differ after the first\n"
        "rounding-level difference of the log-posterior, so the step counts may too.\n\n"
        "| card | fit | with the plain gain | ratio |\n|---|---|---|---|\n" + "\n".join(fits),
    )


if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) > 1 else "likelihood"
    if part == "accuracy":
        n = int(sys.argv[sys.argv.index("--sims") + 1]) if "--sims" in sys.argv else 50
        accuracy(n)
    elif part == "medians":
        medians(int(sys.argv[sys.argv.index("--records") + 1]) if "--records" in sys.argv else 8)
    else:
        {"likelihood": likelihood, "fit": fit, "scaling": scaling, "boat": boat}[part]()
