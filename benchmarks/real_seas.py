"""Real seas (issue 28): the misfit check's false alarms and power, and boats on the real CDIP 067 record.

    python benchmarks/real_seas.py false-alarm --card generic_oscillator --sims 40 [--seed 2028]
    python benchmarks/real_seas.py false-alarm --card sailboat_pitch --sims 30 [--first 15]
    python benchmarks/real_seas.py false-alarm --card cantilever_tree --sims 40
    python benchmarks/real_seas.py two-mode --sims 10          # generic card, a second mode it cannot describe
    python benchmarks/real_seas.py bimodal --sims 3            # sailboat_pitch on a synthetic Ochi-Hubble sea
    python benchmarks/real_seas.py cdip [--cases 12]           # boats driven by the real buoy record
    python benchmarks/real_seas.py report                      # reports/real_seas.md from the records

Every part appends one JSON line per simulation to ``reports/real_seas/<part>.jsonl`` (a rerun
skips the indices already there), so a long run can stop and resume; ``report`` rebuilds the
tables from those files.  Run with ``nice``; the boats take ~100-200 s per fit on the shared machine.

* **false-alarm**: the card's own calibration design (every sampled parameter from the prior,
  the time-domain simulator, the fit as ``vida fit`` runs it: ``run_simulation``'s seeds), so the
  model is right and the misfit warning should fire on at most ~``MISFIT_ALPHA`` of them.
* **two-mode**: the same generic-oscillator design plus a second, lightly damped mode in the
  tracked signal (the card has one): the warning should fire.
* **bimodal**: the pitch card's boat on a synthetic two-peaked sea (Ochi-Hubble: an 16 s swell and
  a 5 s wind sea) through the time-domain chain.
* **cdip**: boats of several sizes (resonances 0.2-0.6 Hz, pitch and roll) driven by the real
  CDIP 067 elevation, segments from both sides of its gap, fitted with the sailboat cards with the
  hull priors' medians set to the boat; truth ``H_s`` over the band the true hull sees.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DATA = ROOT.parent / "shared" / "data"
OUT = ROOT / "reports" / "real_seas"
#: Each fit's record and posterior draws (not committed: ~1 MB each), so that the check can be rerun
#: without refitting (``recheck``).
FITS = Path(tempfile.gettempdir()) / "real_seas_fits"
DURATION = {"generic_oscillator": (60.0, 30.0), "cantilever_tree": (60.0, 30.0), "sailboat_pitch": (180.0, 10.0), "sailboat_roll": (180.0, 10.0)}


def _done(part: str) -> set:
    path = OUT / f"{part}.jsonl"
    if not path.is_file():
        return set()
    return {json.loads(line)["key"] for line in path.read_text().splitlines() if line.strip()}


def _append(part: str, rec: dict) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / f"{part}.jsonl", "a") as fh:
        fh.write(json.dumps(rec) + "\n")
    print(part, {k: rec[k] for k in rec if k in ("key", "p_value", "misfit", "elapsed_s", "covered")}, file=sys.stderr,
          flush=True)


def _interval(draws, truth):
    q = np.quantile(np.asarray(draws, float), [0.05, 0.5, 0.95])
    return {"truth": float(truth), "q05": float(q[0]), "q50": float(q[1]), "q95": float(q[2]),
            "covered": bool(q[0] <= truth <= q[2])}


def _criticism_record(crit) -> dict:
    d = crit.as_dict()
    return {"p_value": d["p_value"], "p_values": d["p_values"], "misfit": d["misfit"], "warning": crit.warning,
            "worst_band_hz": d["worst_band_hz"], "worst_band_ratio": d["worst_band_ratio"]}


def _save_fit(part, key, fit, **meta):
    FITS.mkdir(parents=True, exist_ok=True)
    weights = getattr(fit.model.likelihood, "weights", None)
    weights = np.zeros(0) if weights is None else weights
    np.savez(FITS / f"{part}_{key.replace(':', '_')}.npz", y=fit.model.y, dt=fit.model.dt, theta=fit.flat_theta(),
             seed=fit.seed, likelihood=fit.model.likelihood_kind, bin_weights=weights, meta=json.dumps(meta))


def _fit_and_criticise(y, fps, card, fit_seed, rest=None, part=None, key=None):
    from vida_bayes.fit.criticism import criticise_fit
    from vida_bayes.fit.run import fit_signal

    fit = fit_signal(y, 1.0 / fps, card, method="bayes", seed=fit_seed, progress=False, rest=rest)
    if part is not None:
        _save_fit(part, key, fit, card=card.name)
    return fit, criticise_fit(fit)


def _rebuild(path):
    """A stand-in for a saved fit's ``FitResult`` (its model, seed and draws): what the check and LOO read."""
    import copy
    from types import SimpleNamespace

    from vida_bayes.cards import load_card
    from vida_bayes.fit.likelihood import CorrelationWeighted, DebiasedWhittle, TaperedWhittle, correlation_at
    from vida_bayes.fit.model import OscillatorModel
    from vida_bayes.fit.run import RestSpec
    from vida_bayes.simulate._card import calibration_rest

    z = np.load(path)
    meta = json.loads(str(z["meta"]))
    card = boat_card(BOATS[meta["boat"]], meta.get("sea_spectrum")) if "boat" in meta else load_card(meta["card"])
    y, dt = z["y"], float(z["dt"])
    rest = RestSpec.from_card(card) if "boat" in meta else calibration_rest(card)
    ph = copy.copy(card.phenomenon).bind(y, dt, rest, {}) if card.phenomenon is not None else None
    model = OscillatorModel(y, dt, card, phenomenon=ph)
    theta = z["theta"]
    kind = str(z["likelihood"])
    likelihood = DebiasedWhittle(model.record) if "debiased" in kind else TaperedWhittle(model.record)
    if "weighted" in kind:  # the bins' correlation at the draws' median (the fit's: at its mode)
        likelihood = CorrelationWeighted(likelihood, correlation_at(likelihood, np.median(theta, axis=0), model.log_gain))
    model = model.with_likelihood(likelihood)
    return SimpleNamespace(model=model, seed=int(z["seed"]), flat_theta=lambda: theta)


def compare(sea_spectrum: str = "ochi_hubble"):
    """PSIS-LOO over bins of the JONSWAP fit against the ``sea_spectrum`` fit of the same CDIP records."""
    from vida_bayes.fit.criticism import compare_models

    part = f"cdip_{sea_spectrum}"
    other = {r["key"]: r for r in _load(part)}
    out = []
    for r in _load("cdip"):
        a, b = (FITS / f"{p}_{r['key'].replace(':', '_')}.npz" for p in ("cdip", part))
        if r["key"] not in other or not (a.is_file() and b.is_file()):
            continue
        table = compare_models({"jonswap": _rebuild(a), sea_spectrum: _rebuild(b)})
        row = {"key": r["key"], "best": str(table.index[0]),
               "elpd": {k: float(table.loc[k, "elpd_loo"]) for k in table.index},
               "elpd_diff": float(table["elpd_diff"].iloc[1]), "dse": float(table["dse"].iloc[1]),
               "warning_pareto_k": bool(table["warning"].any())}
        out.append(row)
        print(row, flush=True)
    (OUT / f"compare_{sea_spectrum}.json").write_text(json.dumps(out, indent=1))


#: The check's statistics before ``freq_corr`` was added (for the before/after columns).
WITHOUT_FREQ_CORR = ("band_max", "band_sq", "cvm")


def recheck(part: str):
    """The check again on the saved records and draws (after a change to it), without refitting.

    Rewrites the check's fields of ``reports/real_seas/<part>.jsonl`` (the old ones kept under
    ``"criticism_before_recheck"``) for every record whose draws are saved.
    """
    from vida_bayes.fit.criticism import criticise_fit

    recs = _load(part)
    for r in recs:
        path = FITS / f"{part}_{r['key'].replace(':', '_')}.npz"
        if not path.is_file():
            print(f"{part} {r['key']}: no saved draws, left as it was", file=sys.stderr)
            continue
        fit = _rebuild(path)
        crit = criticise_fit(fit)
        new = _criticism_record(crit)
        # the same draws and replicates, combined without freq_corr: the check as it was before it
        new["p_value_without_freq_corr"] = criticise_fit(fit, statistics=WITHOUT_FREQ_CORR).p_value
        r.setdefault("criticism_before_recheck", {k: r.get(k) for k in new})
        r.update(new)
        if "criticism" in r:
            r["criticism"] = crit.as_dict()
        print(part, r["key"], f"p = {crit.p_value:.4f}", crit.p_values, flush=True)
    (OUT / f"{part}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))


def false_alarm(card_name: str, n_sims: int, seed: int, part: str | None = None, second_mode: bool = False,
                first: int = 0):
    """The card's calibration design (optionally with a second mode added to the record), simulations
    ``first .. n_sims - 1`` (so that a second process can take the upper half of the list)."""
    from vida_bayes.calibration._sim import simulation_seeds
    from vida_bayes.cards import load_card
    from vida_bayes.simulate import simulate_oscillator, white_psd
    from vida_bayes.simulate._card import calibration_rest, truth_from_prior

    part = part or f"false_alarm_{card_name}"
    card = load_card(card_name)
    duration, fps = DURATION[card_name]
    for i in range(first, n_sims):
        key = f"{seed}:{i}"
        if key in _done(part):
            continue
        t0 = time.perf_counter()
        sim_rng, fit_seed, _ = simulation_seeds(seed, i)
        kwargs, _theta = truth_from_prior(card, duration, fps, sim_rng)
        sim = simulate_oscillator(duration=duration, fps=fps, rng=sim_rng, **kwargs)
        y = sim.y
        extra = {}
        if second_mode:
            # a second mode at 1.9-2.6 f0 (below Nyquist), zeta 0.01-0.02, with 20-50 % of the first's variance
            f2 = min(sim.params["f0"] * sim_rng.uniform(1.9, 2.6), 0.4 * fps)
            z2 = sim_rng.uniform(0.01, 0.02)
            w2 = 2 * np.pi * f2
            m2 = simulate_oscillator(w2, 2 * z2 * w2, white_psd(1.0), duration, fps, 0.0, rng=sim_rng)
            x1 = sim.x - sim.x.mean()
            x2 = m2.x - m2.x.mean()
            share = sim_rng.uniform(0.2, 0.5)
            y = y + x2 * np.sqrt(share * x1.var() / x2.var())
            extra = {"second_mode_hz": float(f2), "second_zeta": float(z2), "variance_share": float(share)}
        fit, crit = _fit_and_criticise(y, fps, card, fit_seed, rest=calibration_rest(card), part=part, key=key)
        p = fit.physical()
        rec = {"key": key, "card": card_name, "index": i, "fit_seed": fit_seed, **_criticism_record(crit), **extra,
               "f0": _interval(p["f0"].ravel(), sim.params["f0"]), "zeta": _interval(p["zeta"].ravel(), sim.params["zeta"]),
               "fit_warnings": list(fit.warnings), "elapsed_s": time.perf_counter() - t0}
        rec["covered"] = rec["f0"]["covered"] and rec["zeta"]["covered"]
        _append(part, rec)


# -- boats on waves --------------------------------------------------------------------------------

#: The boats: axis, hull (m) and the truth of the mode; the hull priors' medians are set to the hull.
BOATS = {
    "dinghy_pitch": dict(axis="pitch", L=3.0, B=1.4, d=0.3, H=0.9, f0=0.60, zeta=0.15),
    "boxhull_pitch": dict(axis="pitch", L=4.5, B=2.0, d=0.6, H=1.6, f0=0.45, zeta=0.12),
    "sailboat8_pitch": dict(axis="pitch", L=8.0, B=3.0, d=1.0, H=2.5, f0=0.33, zeta=0.12),
    "yacht12_pitch": dict(axis="pitch", L=12.0, B=4.0, d=1.5, H=3.5, f0=0.22, zeta=0.08),
    "sailboat8_roll": dict(axis="roll", L=8.0, B=3.0, d=1.0, H=2.5, f0=0.25, zeta=0.10),
    "boxhull_roll": dict(axis="roll", L=4.5, B=2.0, d=0.6, H=1.6, f0=0.50, zeta=0.12),
}
#: Cases in run order: (boat, side of the gap: 0 before, 1 after, offset into that side's record in s).
CASES = [("boxhull_pitch", 0, 200), ("sailboat8_roll", 1, 200), ("sailboat8_pitch", 1, 1400), ("dinghy_pitch", 0, 1400),
         ("yacht12_pitch", 1, 2600), ("boxhull_roll", 0, 2600), ("boxhull_pitch", 1, 3800), ("sailboat8_roll", 0, 3800),
         ("sailboat8_pitch", 0, 5000), ("dinghy_pitch", 1, 5000), ("yacht12_pitch", 0, 5900), ("boxhull_roll", 1, 5900)]
SIGMA_NOISE = 2e-4  # rad: the cards' tracking noise
WINDOW_S = 900.0  # the stretch of record handed to the simulator (longer than warm-up + record)


#: Priors of the other sea kinds' extra tables (the wind sea keeps the card's hs and tp priors).
SEA_PRIORS = {"hs_swell": {"dist": "lognormal", "median": 1.0, "sigma": 1.0},
              "tp_swell": {"dist": "lognormal", "median": 14.0, "sigma": 0.35},
              "shape": {"dist": "lognormal", "median": 1.5, "sigma": 0.5},
              "shape_swell": {"dist": "lognormal", "median": 3.0, "sigma": 0.5},
              "tail": {"dist": "lognormal", "median": 5.0, "sigma": 0.15},
              "cutoff": {"dist": "lognormal", "median": 6.0, "sigma": 0.6}}


def boat_card(boat: dict, sea_spectrum: str | None = None):
    """The shipped sailboat card for the boat's axis, hull priors' medians and ``[simulate]`` set to the boat."""
    from vida_bayes.cards import card_from_dict
    from vida_bayes.phenomena.seas import SEA_KINDS

    name = "sailboat_pitch" if boat["axis"] == "pitch" else "sailboat_roll"
    raw = tomllib.loads((ROOT / "models" / f"{name}.toml").read_text())
    ph = raw["phenomenon"]
    for key, v in (("hull_length", "L"), ("hull_beam", "B"), ("draft", "d"), ("hull_height", "H")):
        ph[key]["median"] = float(boat[v])
    raw["simulate"].update(omega0=2 * np.pi * boat["f0"], zeta=boat["zeta"], sigma_noise=SIGMA_NOISE)
    if sea_spectrum is not None:
        ph["spectrum"] = sea_spectrum
        ph.update({k: v for k, v in SEA_PRIORS.items() if k in SEA_KINDS[sea_spectrum]})
        raw["sampler"]["n_walkers"] = max(raw["sampler"].get("n_walkers", 32), 2 * (3 + 6 + 2 + len(SEA_KINDS[sea_spectrum])) + 2)
    return card_from_dict(raw)


def cdip_segments():
    """``(rate, [z before the gap, z after it])`` of the CDIP 067 record (m), the flagged samples left out."""
    import h5netcdf

    with h5netcdf.File(DATA / "cdip067_waves.nc", "r") as f:
        g = f.groups["XYZ"]
        z = np.asarray(g.variables["z"][...], dtype=float)
        flag = np.asarray(g.variables["FlagPrimary"][...])
        rate = float(g.variables["SampleRate"][...])
    good = np.append(flag != 9, False)
    runs, start = [], None
    for i, v in enumerate(good):
        if v and start is None:
            start = i
        elif not v and start is not None:
            runs.append((start, i))
            start = None
    runs = sorted(runs, key=lambda r: r[1] - r[0])[-2:]  # the two long runs, in time order
    runs.sort()
    return rate, [z[a:b] for a, b in runs]


def visible_band_hs(eta, fps, boat, depth=None):
    """``4 std`` of ``eta`` (m) over the band the true hull sees (the fit's definition), and that band (Hz)."""
    from vida_bayes.phenomena.waves import VISIBLE_FRACTION, hull_transfer

    n = len(eta)
    E = np.fft.rfft(eta - eta.mean())
    nu = np.arange(1, n // 2)
    freq = nu * fps / n
    along = boat["L"] if boat["axis"] == "pitch" else boat["B"]
    absT = np.abs(hull_transfer(2 * np.pi * freq, along, boat["d"], boat["H"], 1.0, depth))
    vis = absT >= VISIBLE_FRACTION * absT.max()
    mask = np.zeros(len(E), dtype=bool)
    mask[nu[vis]] = True
    return float(4 * np.fft.irfft(np.where(mask, E, 0), n=n).std()), [float(freq[vis].min()), float(freq[vis].max())]


def boat_case(part: str, key: str, boat_name: str, eta_record, seed: int, extra: dict, sea_spectrum=None):
    """Simulate a boat under ``eta_record`` (t, eta), fit it as ``vida fit`` does, record truth against intervals."""
    from vida_bayes.fit.api import write_fit_folder

    boat = BOATS[boat_name]
    card = boat_card(boat, sea_spectrum)
    duration, fps = DURATION[card.name]
    t0 = time.perf_counter()
    rec = card.phenomenon.simulate(card, duration, fps, np.random.default_rng(seed), eta_record=eta_record)
    eta = rec.extra["eta"]
    hs_true, band_true = visible_band_hs(eta, fps, boat)
    from vida_bayes.fit.run import fit_signal

    fit = fit_signal(rec.y, 1.0 / fps, card, method="bayes", seed=seed, progress=False)
    _save_fit(part, key, fit, boat=boat_name, sea_spectrum=sea_spectrum)
    with tempfile.TemporaryDirectory() as tmp:
        summary = write_fit_folder(fit, Path(tmp) / "fit", seed=seed)
    par = summary["parameters"]

    def row(name, truth):
        s = par[name]
        return {"truth": float(truth), "q05": s["q05"], "q50": s["q50"], "q95": s["q95"],
                "covered": bool(s["q05"] <= truth <= s["q95"])}

    out = {"key": key, "boat": boat_name, **boat, **extra, "seed": seed, "sea_spectrum": sea_spectrum or "jonswap",
           "f0_row": row("f0", rec.params["f0"]), "zeta_row": row("zeta", rec.params["zeta"]),
           "hs_band_row": row("wave_height_significant", hs_true), "band_true_hz": band_true,
           "band_fit_hz": summary["phenomenon"].get("visible_band_hz"), "hs_record_4std": float(4 * eta.std()),
           "draft_row": row("draft", boat["d"]) if "draft" in par else None,
           "jonswap": {k: par[k]["q50"] for k in ("jonswap_hs", "jonswap_tp") if k in par},
           "criticism": summary.get("criticism"), "warnings": summary["warnings"],
           "elapsed_s": time.perf_counter() - t0}
    crit = summary.get("criticism") or {}
    out.update(p_value=crit.get("p_value"), misfit=crit.get("misfit"))
    out["covered"] = all(out[k]["covered"] for k in ("f0_row", "zeta_row", "hs_band_row"))
    _append(part, out)


def cdip(n_cases: int, sea_spectrum=None, reverse: bool = False):
    """The CDIP cases; ``reverse`` runs them last first, so that a second process can share the list
    (each case is claimed in ``reports/real_seas/claims/`` before it starts)."""
    rate, sides = cdip_segments()
    part = "cdip" if sea_spectrum is None else f"cdip_{sea_spectrum}"
    order = list(enumerate(CASES[:n_cases]))
    for j, (boat_name, side, offset) in (order[::-1] if reverse else order):
        key = f"{boat_name}:{side}:{offset}"
        claim = OUT / "claims" / f"{part}_{key.replace(':', '_')}"
        if key in _done(part) or claim.exists():
            continue
        claim.parent.mkdir(parents=True, exist_ok=True)
        claim.write_text(str(os.getpid()))
        z = sides[side]
        a = int(offset * rate)
        b = a + int(WINDOW_S * rate)
        if b > len(z):
            raise RuntimeError(f"case {key}: the record's side {side} holds {len(z) / rate:.0f} s, not {b / rate:.0f}")
        zs = z[a:b]
        t = np.arange(len(zs)) / rate
        boat_case(part, key, boat_name, (t, zs), 1000 + j,
                  {"side": "before the gap" if side == 0 else "after the gap", "offset_s": offset,
                   "hs_window_4std": float(4 * zs.std())}, sea_spectrum)


def bimodal(n_sims: int):
    """The pitch card's own boat on synthetic Ochi-Hubble seas (a swell and a wind sea)."""
    from vida_bayes.phenomena.seas import gaussian_sea_record, ochi_hubble

    part = "bimodal"
    done = _done(part)
    boats = ["sailboat8_pitch", "boxhull_pitch", "sailboat8_roll"]
    for i in range(n_sims):
        key = f"oh:{i}"
        if key in done:
            continue
        rng = np.random.default_rng([2028, i])
        sea = dict(hs1=1.0, tp1=16.0, lambda1=3.0, hs2=0.8, tp2=5.0, lambda2=1.5)
        t, eta = gaussian_sea_record(lambda f: ochi_hubble(f, **sea), WINDOW_S, 1.0 / 80, rng)
        boat_case(part, key, boats[i % len(boats)], (t, eta), 3000 + i, {"sea": sea})


# -- the report ------------------------------------------------------------------------------------

def _load(part):
    """The part's records, one per key (the last written, should two processes have run the same case)."""
    path = OUT / f"{part}.jsonl"
    if not path.is_file():
        return []
    recs = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            recs[r["key"]] = r
    return list(recs.values())


def _q(r, fmt="{:.3g}"):
    return f"{fmt.format(r['truth'])} | {fmt.format(r['q05'])} / {fmt.format(r['q50'])} / {fmt.format(r['q95'])} | " \
           f"{'yes' if r['covered'] else '**no**'}"


def report():
    lines = ["# Real seas: the misfit check, and boats on the real CDIP 067 record", "",
             "Produced by `benchmarks/real_seas.py` (commands under each table) from the records in "
             "`reports/real_seas/*.jsonl`. The check: `vida_bayes/fit/criticism.py` (a posterior predictive check of "
             "the tapered periodogram's residuals I/λ, 400 draws, each with a replicated periodogram simulated as a "
             "Gaussian record of the model's autocovariance and tapered like the data; min-p of band_max, band_sq, cvm "
             "and freq_corr; flagged when p < 0.01). Every p-value below is the check's on the fit's saved draws "
             "(`recheck`), so all parts use the same check; \"without freq_corr\" is the same check combining only "
             "the three statistics it had before.", ""]
    notes = OUT / "notes.md"
    if notes.is_file():
        lines += [notes.read_text().strip(), ""]
    for card in ("generic_oscillator", "cantilever_tree", "sailboat_pitch", "sailboat_roll"):
        recs = _load(f"false_alarm_{card}")
        if not recs:
            continue
        p = np.array([r["p_value"] for r in recs])
        fired = int(sum(r["misfit"] for r in recs))
        before = [r["p_value_without_freq_corr"] < 0.01 for r in recs if "p_value_without_freq_corr" in r]
        lines += [f"## False alarms: `{card}` on its own model ({len(recs)} simulations)", "",
                  f"Warning fired on **{fired} of {len(recs)}** ({fired / len(recs):.1%}); posterior predictive p-values: "
                  f"min {p.min():.3f}, 5 % {np.quantile(p, 0.05):.3f}, median {np.median(p):.3f}; below 0.05: "
                  f"{int(np.sum(p < 0.05))}. Per statistic, below 0.01: "
                  + ", ".join(f"{k} {int(sum(r['p_values'][k] < 0.01 for r in recs))}"
                              for k in ("band_max", "band_sq", "cvm", "freq_corr") if k in recs[0]["p_values"])
                  + (f". Without freq_corr: fired on {int(sum(before))} of {len(before)}" if before else "")
                  + f". f0 and ζ both inside their 90 % intervals in {int(sum(r['covered'] for r in recs))} of {len(recs)}. "
                  f"Mean time per simulation (fit + check) {np.mean([r['elapsed_s'] for r in recs]):.0f} s.", "",
                  f"Command: `nice -n 10 .venv/bin/python benchmarks/real_seas.py false-alarm --card {card} --sims {len(recs)}`", ""]
    recs = _load("two_mode")
    if recs:
        fired = int(sum(r["misfit"] for r in recs))
        lines += [f"## Power: `generic_oscillator` with a second mode it cannot describe ({len(recs)} simulations)", "",
                  "The calibration design plus a second, lightly damped mode (1.9–2.6 f0, ζ 0.01–0.02, 20–50 % of the "
                  f"first mode's variance) in the tracked signal. Warning fired on **{fired} of {len(recs)}**; f0 and ζ "
                  f"inside their 90 % intervals in {int(sum(r['covered'] for r in recs))}.", "",
                  "| sim | second mode (Hz) | share | p | fired | worst band (Hz) | ratio there | f0, ζ covered |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in recs:
            lo, hi = r["worst_band_hz"]
            lines.append(f"| {r['index']} | {r['second_mode_hz']:.3g} | {r['variance_share']:.2f} | {r['p_value']:.3g} | "
                         f"{'yes' if r['misfit'] else 'no'} | {lo:.3g}–{hi:.3g} | {r['worst_band_ratio']:.2g} | "
                         f"{'yes' if r['covered'] else 'no'} |")
        lines += ["", f"Command: `nice -n 10 .venv/bin/python benchmarks/real_seas.py two-mode --sims {len(recs)}`", ""]
    parts = [("cdip", "Boats on the real CDIP 067 record, fitted with the shipped sailboat cards (JONSWAP sea)"),
             ("bimodal", "Boats on synthetic bimodal (Ochi–Hubble) seas, shipped cards")]
    parts += [(f"cdip_{k}", f"The same CDIP cases fitted with `spectrum = \"{k}\"`") for k in ("ochi_hubble", "jonswap_sum",
                                                                                            "generalised")]
    for part, title in parts:
        recs = _load(part)
        if not recs:
            continue
        lines += [f"## {title} ({len(recs)} cases)", "",
                  "| boat | axis, L × B × d (m) | segment | f0 truth (Hz) | f0 5 / 50 / 95 % | in? | ζ truth | ζ 5 / 50 / 95 % | in? "
                  "| band H_s truth (m) | band H_s 5 / 50 / 95 % | in? | band (Hz) | p without freq_corr | freq_corr p | p "
                  "| misfit warning |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in recs:
            seg = f"{r['side']}, +{r['offset_s']} s" if "side" in r else "synthetic"
            lo, hi = r["band_true_hz"]
            lines.append(f"| {r['boat']} | {r['axis']}, {r['L']:g} × {r['B']:g} × {r['d']:g} | {seg} | {_q(r['f0_row'])} | "
                         f"{_q(r['zeta_row'])} | {_q(r['hs_band_row'])} | {lo:.3g}–{hi:.3g} | "
                         f"{r.get('p_value_without_freq_corr', float('nan')):.3g} | "
                         f"{r.get('p_values', {}).get('freq_corr', float('nan')):.3g} | "
                         f"{r['p_value']:.3g} | {'**fired**' if r['misfit'] else 'no'} |")
        rows = ("f0_row", "zeta_row", "hs_band_row")
        cov = {k: sum(r[k]["covered"] for r in recs) for k in rows}
        missed = [r for r in recs if not r["covered"]]
        caught = sum(r["misfit"] for r in missed)
        caught_before = sum(r.get("p_value_without_freq_corr", 1.0) < 0.01 for r in missed)
        lines += ["", f"Covered: f0 {cov['f0_row']}/{len(recs)}, ζ {cov['zeta_row']}/{len(recs)}, band H_s "
                  f"{cov['hs_band_row']}/{len(recs)}. Cases with any of the three missed: {len(missed)}; of those, the "
                  f"misfit warning fired in {caught} (without freq_corr: {caught_before}). Warning fired in "
                  f"{sum(r['misfit'] for r in recs)} of {len(recs)} cases overall.", "",
                  f"Command: `nice -n 10 .venv/bin/python benchmarks/real_seas.py {part.split('_')[0]} "
                  f"{'--cases' if part.startswith('cdip') else '--sims'} {len(recs)}"
                  f"{' --sea-spectrum ' + part[5:] if part.startswith('cdip_') else ''}`", ""]
    for path in sorted(OUT.glob("compare_*.json")):
        rows = json.loads(path.read_text())
        if not rows:
            continue
        kind = path.stem[len("compare_"):]
        lines += [f"## Model comparison on the same CDIP records: JONSWAP against `{kind}` ({len(rows)} records)", "",
                  "PSIS-LOO over the periodogram's bins (each bin's weighted Whittle term one observation; ArviZ "
                  "`az.compare`), `vida_bayes.fit.criticism.compare_models`. elpd_diff: how much worse the second "
                  "model predicts the bins (in nats), dse its standard error.", "",
                  "| case | better | elpd (jonswap) | elpd (" + kind + ") | elpd_diff | dse | Pareto k warning |",
                  "|---|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['key']} | {r['best']} | {r['elpd']['jonswap']:.1f} | {r['elpd'][kind]:.1f} | "
                         f"{r['elpd_diff']:.1f} | {r['dse']:.1f} | {'yes' if r['warning_pareto_k'] else 'no'} |")
        lines += ["", f"Command: `nice -n 10 .venv/bin/python benchmarks/real_seas.py compare {kind}` (from the saved fits)", ""]
    (ROOT / "reports" / "real_seas.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    args = sys.argv[1:]
    if not args:
        print(__doc__)
        return 2

    def opt(name, default):
        return type(default)(args[args.index(name) + 1]) if name in args else default

    part = args[0]
    if part == "false-alarm":
        false_alarm(opt("--card", "generic_oscillator"), opt("--sims", 40), opt("--seed", 2028), first=opt("--first", 0))
    elif part == "two-mode":
        false_alarm("generic_oscillator", opt("--sims", 10), opt("--seed", 2029), part="two_mode", second_mode=True)
    elif part == "bimodal":
        bimodal(opt("--sims", 3))
    elif part == "cdip":
        if not (DATA / "cdip067_waves.nc").is_file():
            print(f"no {DATA / 'cdip067_waves.nc'}", file=sys.stderr)
            return 2
        cdip(opt("--cases", 12), opt("--sea-spectrum", "") or None, reverse="--reverse" in args)
    elif part == "compare":
        compare(args[1] if len(args) > 1 else "ochi_hubble")
    elif part == "recheck":
        recheck(args[1])
    elif part == "report":
        report()
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
