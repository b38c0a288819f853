"""Phenomena benchmarks (issue 4): coverage on simulated trees and boats, and a real wave record.

    python benchmarks/bench_phenomena.py [--wind-sims 40] [--wave-sims 40] [--from-prior] [--cdip] [--jobs J]

Writes reports/bench_phenomena_<part>.md (wind, wind_prior, waves, waves_prior, cdip).  ``--jobs``
runs the boats J at a time (processes).
With ``--from-prior`` the scale the data cannot fix (wind: kappa; waves: the
hull, and the sea state) is drawn from the card's priors, so 90 % intervals
should cover 90 % of the time; without it the truth sits at the priors'
medians and coverage above nominal is expected.  Each simulation uses the card's own truth
([simulate] and [phenomenon.simulate]) with a different seed, fitted as users
fit (`vida fit`, same settings).
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vida_bayes.cli import main as vida  # noqa: E402

DATA = ROOT.parent / "shared" / "data"


def _run(argv):
    code = vida(argv)
    if code != 0:
        raise RuntimeError(f"vida {' '.join(argv)} exited {code}")


def wind(n_sims: int, tmp: Path, from_prior: bool = False):
    rows = []
    for i in range(n_sims):
        d = tmp / f"wind{i}"
        _run(["simulate", "--model", "cantilever_tree", "--seed", str(1000 + i), "--out", str(d / "sim")]
             + (["--from-prior"] if from_prior else []))
        truth = json.loads((d / "sim" / "truth.json").read_text())["parameters"]
        _run(["fit", str(d / "sim" / "tracks.csv"), "--model", "cantilever_tree", "--rest", str(truth["x_rest"]),
              "--seed", str(i), "--no-progress", "--out", str(d / "fit")])
        s = json.loads((d / "fit" / "summary.json").read_text())
        import xarray as xr

        with xr.open_dataset(d / "fit" / "phenomenon.nc", engine="h5netcdf") as ds:
            speed = ds["wind_speed"].values
        v_true = np.loadtxt(d / "sim" / "truth_force.csv", delimiter=",", skiprows=1)[:, 4]
        lo, hi = np.percentile(speed, [5, 95], axis=0)
        q = s["parameters"]["wind_mean_speed"]
        rows.append({"covered": q["q05"] <= truth["wind_mean_speed"] <= q["q95"],
                     "inside_band": float(np.mean((v_true >= lo) & (v_true <= hi))),
                     "rel_width": (q["q95"] - q["q05"]) / truth["wind_mean_speed"]})
        print(f"wind {i + 1}/{n_sims}", rows[-1], file=sys.stderr)
    return rows


def _wave_sim(i: int, tmp: Path, from_prior: bool) -> dict:
    """Simulate boat ``i`` (seed 2000 + i), fit it as users do, and say what its intervals cover."""
    d = tmp / f"wave{i}"
    _run(["simulate", "--model", "sailboat_pitch", "--duration", "120", "--fps", "10", "--seed", str(2000 + i),
          "--out", str(d / "sim")] + (["--from-prior"] if from_prior else []))
    truth = json.loads((d / "sim" / "truth.json").read_text())["parameters"]
    t0 = time.perf_counter()
    _run(["fit", str(d / "sim" / "tracks.csv"), "--model", "sailboat_pitch", "--seed", str(i), "--no-progress",
          "--out", str(d / "fit")])
    s = json.loads((d / "fit" / "summary.json").read_text())
    lo_f, hi_f = s["phenomenon"]["visible_band_hz"]
    eta = np.loadtxt(d / "sim" / "truth_force.csv", delimiter=",", skiprows=1)[:, 4]
    E = np.fft.rfft(eta)
    f = np.fft.rfftfreq(len(eta), 0.1)
    E[(f < lo_f) | (f > hi_f)] = 0
    hs_vis = 4 * np.fft.irfft(E, n=len(eta)).std()
    p = s["parameters"]

    def inside(name, value):
        return bool(p[name]["q05"] <= value <= p[name]["q95"])

    row = {"covered_visible": inside("wave_height_significant", hs_vis),
           "covered_jonswap_hs": inside("jonswap_hs", truth["jonswap_hs"]),
           "covered_jonswap_tp": inside("jonswap_tp", truth["jonswap_tp"]),
           "covered_period_peak": inside("wave_period_peak", truth["wave_period_peak"]),
           "omega0_covered": inside("omega0", truth["omega0"]),
           "rel_width": (p["wave_height_significant"]["q95"] - p["wave_height_significant"]["q05"]) / hs_vis,
           "fit_s": time.perf_counter() - t0}
    print(f"wave {i + 1}", row, file=sys.stderr, flush=True)
    return row


def waves(n_sims: int, tmp: Path, from_prior: bool = False, jobs: int = 1):
    if jobs <= 1:
        return [_wave_sim(i, tmp, from_prior) for i in range(n_sims)]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(jobs) as pool:  # one simulation per worker; seeds per simulation, not per worker
        return list(pool.map(_wave_sim, range(n_sims), [tmp] * n_sims, [from_prior] * n_sims))


SHIP = """
[card]
name = "ship_pitch_cdip"
description = "A 150 m ship pitching in the CDIP 067 record (benchmark only)."
signal = "angle"
signal_units = "rad"
[prior.omega0]
dist = "loguniform"
lower = 0.2
upper = 2.0
[prior.zeta]
dist = "loguniform"
lower = 0.02
upper = 0.6
[prior.sigma_noise]
dist = "loguniform"
lower = 1e-6
upper = 1e-2
[force_spectrum]
kind = "free"
n_knots = 6
step_sd = 0.25
band_hz = [0.03, 0.5]
[force_spectrum.level]
dist = "lognormal"
median = 1.0
sigma = 0.3
[likelihood]
kind = "debiased_whittle"
[phenomenon]
kind = "waves"
axis = "pitch"
spectrum = "jonswap"
peak_enhancement = 3.3
[phenomenon.hs]
dist = "lognormal"
median = 1.5
sigma = 1.0
[phenomenon.tp]
dist = "lognormal"
median = 12.0
sigma = 0.6
[phenomenon.hull_length]
dist = "lognormal"
median = 150.0
sigma = 0.05
[phenomenon.hull_beam]
dist = "lognormal"
median = 25.0
sigma = 0.1
[phenomenon.draft]
dist = "lognormal"
median = 8.0
sigma = 0.1
[phenomenon.hull_height]
dist = "lognormal"
median = 15.0
sigma = 0.1
[phenomenon.water_density]
dist = "lognormal"
median = 1025
sigma = 0.01
[phenomenon.added_inertia]
dist = "lognormal"
median = 1.3
sigma = 0.15
[sampler]
n_walkers = 32
screen_draws = 1000
[simulate]
omega0 = 0.6
zeta = 0.15
sigma_noise = 2e-5
oversample = 8
[simulate.force_psd]
kind = "white"
level = 1.0
"""


#: The CDIP ship's pitch-frequency priors (rad/s): a wide one, and the period a naval architect
#: would state for a 150 m hull (8-14 s; the simulated ship pitches at 0.6 rad/s, 10.5 s).
CDIP_PRIORS = {"wide": (0.2, 2.0), "informed": (0.45, 0.8)}


def cdip(tmp: Path):
    import h5netcdf

    from vida_bayes.cards import load_card
    from vida_bayes.simulate import write_simulation

    with h5netcdf.File(DATA / "cdip067_waves.nc", "r") as f:
        g = f.groups["XYZ"]
        z = np.asarray(g.variables["z"][...], dtype=float)
        flag = np.asarray(g.variables["FlagPrimary"][...])
        rate = float(g.variables["SampleRate"][...])
        hs_buoy = np.asarray(f.groups["Wave"].variables["Hs"][...], dtype=float)
        tp_buoy = np.asarray(f.groups["Wave"].variables["Tp"][...], dtype=float)
    good = flag != 9
    # the longest run without the gap
    best, start = (0, 0), None
    for i, v in enumerate(np.append(good, False)):
        if v and start is None:
            start = i
        elif not v and start is not None:
            best = max(best, (start, i), key=lambda r: r[1] - r[0])
            start = None
    zs = z[best[0] : best[1]]
    t = np.arange(len(zs)) / rate
    card_path = tmp / "ship.toml"
    card_path.write_text(SHIP)
    card = load_card(card_path)
    duration = min(t[-1], 3000.0)
    rec = card.phenomenon.simulate(card, duration, 2.0, np.random.default_rng(5), eta_record=(t, zs))
    write_simulation(rec, tmp / "cdip_sim", card, 5)
    # the truth over the band the hull sees, from the same stretch of record
    used = zs[: int(duration * rate)]
    f = np.fft.rfftfreq(len(used), 1 / rate)
    E = np.fft.rfft(used - used.mean())
    out = {"segment_s": float(len(zs) / rate), "duration_s": duration,
           "hs_buoy": [float(hs_buoy.min()), float(hs_buoy.max())], "tp_buoy": [float(tp_buoy.min()), float(tp_buoy.max())],
           "hs_4std_record": float(4 * used.std()), "fits": {}}
    for label, (lo, hi) in CDIP_PRIORS.items():
        d = tmp / f"cdip_fit_{label}"
        _run(["fit", str(tmp / "cdip_sim" / "tracks.csv"), "--model", str(card_path), "--no-progress",
              "--f0-range", f"{lo / (2 * np.pi):.6g},{hi / (2 * np.pi):.6g}", "--out", str(d)])
        s = json.loads((d / "summary.json").read_text())
        lo_f, hi_f = s["phenomenon"]["visible_band_hz"]
        Ev = np.where((f >= lo_f) & (f <= hi_f), E, 0)
        spec = np.convolve(np.abs(Ev) ** 2, np.ones(31) / 31, mode="same")
        out["fits"][label] = {
            "prior": (lo, hi), "visible_band_hz": (lo_f, hi_f),
            "hs_visible_record": float(4 * np.fft.irfft(Ev, n=len(used)).std()),
            "tp_visible_record": float(1 / f[np.argmax(spec)]),
            **{k: s["parameters"][k] for k in ("wave_height_significant", "wave_period_peak", "jonswap_hs", "jonswap_tp",
                                               "omega0", "zeta")},
            "criticism": {k: s["criticism"][k] for k in ("p_value", "p_values", "misfit")},
            "misfit_warnings": [w for w in s["warnings"] if w.startswith("model misfit:")],
        }
    return out


def main():
    args = sys.argv[1:]
    n_wind = int(args[args.index("--wind-sims") + 1]) if "--wind-sims" in args else 40
    n_wave = int(args[args.index("--wave-sims") + 1]) if "--wave-sims" in args else 40
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp())
    cmd = "python benchmarks/bench_phenomena.py " + " ".join(args)
    written = []

    def write(part, lines):
        # one fragment per part, so that a run of one part keeps the others' figures
        lines = lines + [f"Command: `{cmd}` ({time.strftime('%Y-%m-%d')}, {time.perf_counter() - t0:.0f} s on the 2-core machine, "
                         f"1-min load {os.getloadavg()[0]:.1f} at the end)."]
        path = ROOT / "reports" / f"bench_phenomena_{part}.md"
        path.write_text(f"<!-- produced by: {cmd} -->\n" + "\n".join(lines) + "\n")
        written.append(path)
        print("\n".join(lines))

    if n_wind:
        from_prior = "--from-prior" in args
        w = wind(n_wind, tmp, from_prior)
        cov = np.mean([r["covered"] for r in w])
        kappa = ("kappa drawn from its prior for each simulation" if from_prior
                 else "kappa at its prior median, so coverage above nominal is expected")
        write("wind_prior" if from_prior else "wind", [
            f"**Wind** ({n_wind} simulated trees, cantilever_tree card truth, von Kármán wind 6 m/s, {kappa}, seeds 1000+i, "
            "rest position given): ",
            f"90 % interval of the mean wind speed covers the truth in {cov:.2f} of the simulations "
            f"(binomial sd {np.sqrt(0.09 / n_wind):.2f}); median relative width {np.median([r['rel_width'] for r in w]):.2f}; "
            f"true V(t) inside the 90 % band at {np.mean([r['inside_band'] for r in w]):.2f} of all time samples "
            f"(per simulation: median {np.median([r['inside_band'] for r in w]):.2f}, "
            f"range {min(r['inside_band'] for r in w):.2f}–{max(r['inside_band'] for r in w):.2f})."])
    if n_wave:
        from_prior = "--from-prior" in args
        v = waves(n_wave, tmp, from_prior, int(args[args.index("--jobs") + 1]) if "--jobs" in args else 1)
        design = ("the hull and the sea state (H_s, T_p) drawn from the card's priors for each simulation" if from_prior
                  else "JONSWAP H_s = 1 m, T_p = 6 s and the hull at its priors' medians, so coverage above nominal is "
                       "expected")

        def frac(key):
            return f"{np.mean([r[key] for r in v]):.2f}"

        write("waves_prior" if from_prior else "waves", [
            f"**Waves** ({n_wave} simulated boats, sailboat_pitch card, {design}, 120 s at 10 fps, seeds 2000+i): "
            f"90 % interval of H_s (over the hull's visible band) covers the band-limited truth in {frac('covered_visible')} "
            f"(median relative width {np.median([r['rel_width'] for r in v]):.2f}); the JONSWAP H_s parameter covers its "
            f"truth in {frac('covered_jonswap_hs')}, T_p in {frac('covered_jonswap_tp')}; the record's peak period "
            f"(over the true hull's visible band) in {frac('covered_period_peak')}; omega0 in {frac('omega0_covered')} "
            f"(binomial sd {np.sqrt(0.09 / n_wave):.2f}). `vida fit` took {np.median([r['fit_s'] for r in v]):.0f} s per boat "
            f"(median; longest {max(r['fit_s'] for r in v):.0f} s)."])
    if "--cdip" in args and (DATA / "cdip067_waves.nc").is_file():
        c = cdip(tmp)

        def q(v, fmt="{:.2f}"):
            return " / ".join(fmt.format(v[k]) for k in ("q05", "q50", "q95"))

        lines = ["**Real waves** (CDIP 067 buoy, longest segment without the gap: "
                 f"{c['segment_s']:.0f} s, first {c['duration_s']:.0f} s used, driving a simulated 150 m ship pitching at "
                 "0.6 rad/s with ζ = 0.15, its mast angle fitted with a JONSWAP wave card under two priors on the pitch "
                 f"frequency). Buoy's own figures over the record: H_s {c['hs_buoy'][0]:.2f}–{c['hs_buoy'][1]:.2f} m, "
                 f"T_p {c['tp_buoy'][0]:.1f}–{c['tp_buoy'][1]:.1f} s; 4 std(eta) of the stretch used: {c['hs_4std_record']:.2f} m.", "",
                 "| prior on omega0 (rad/s) | omega0 (truth 0.6) | zeta (truth 0.15) | H_s over the visible band (m) | same, from the record | "
                 "peak period (s) | same, from the record | JONSWAP H_s (m) | JONSWAP T_p (s) | model check p | misfit warning |",
                 "|---|---|---|---|---|---|---|---|---|---|---|"]
        for label, r in c["fits"].items():
            lines.append(f"| {label}: {r['prior'][0]:g}–{r['prior'][1]:g} | {q(r['omega0'], '{:.3f}')} | {q(r['zeta'], '{:.3f}')} | "
                         f"{q(r['wave_height_significant'])} | {r['hs_visible_record']:.2f} | {q(r['wave_period_peak'], '{:.1f}')} | "
                         f"{r['tp_visible_record']:.1f} | {q(r['jonswap_hs'])} | {q(r['jonswap_tp'], '{:.1f}')} | "
                         f"{r['criticism']['p_value']:.3g} (freq_corr {r['criticism']['p_values']['freq_corr']:.3g}) | "
                         f"{'**fired**' if r['misfit_warnings'] else 'no'} |")
        lines += ["", "Posterior 5 % / 50 % / 95 %. The visible band is where the hull's moment is at least 30 % of its "
                  f"maximum ({c['fits']['wide']['visible_band_hz'][0]:.3f}–{c['fits']['wide']['visible_band_hz'][1]:.3f} Hz "
                  "for the wide prior). The sea is bimodal (an 18.7 s swell and a broad wind sea around 10 s), which the "
                  "single-peaked JONSWAP cannot describe: where a fit takes the narrow swell peak for the resonance (the "
                  "paper's identifiability assumption, no salient force feature near omega0, fails) omega0 and the wave "
                  "period come out far off; where it finds the resonance, the JONSWAP shape is stretched over both seas, which "
                  "biases omega0 and zeta. "
                  "Model check: the periodogram's posterior predictive check every fit runs (`summary.json` `criticism`; "
                  "the warning fires when its p < 0.01).", ""]
        write("cdip", lines)
    for path in written:
        print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
