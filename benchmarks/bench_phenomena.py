"""Phenomena benchmarks (issue 4): coverage on simulated trees and boats, and a real wave record.

    python benchmarks/bench_phenomena.py [--wind-sims 40] [--wave-sims 40] [--cdip]

Writes reports/bench_phenomena_<part>.md (wind, wind_prior, waves, cdip).  Each simulation uses the card's own truth
([simulate] and [phenomenon.simulate]) with a different seed, fitted as users
fit (`vida fit`, same settings).
"""
from __future__ import annotations

import json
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


def waves(n_sims: int, tmp: Path):
    rows = []
    for i in range(n_sims):
        d = tmp / f"wave{i}"
        _run(["simulate", "--model", "sailboat_pitch", "--duration", "120", "--fps", "10", "--seed", str(2000 + i),
              "--out", str(d / "sim")])
        _run(["fit", str(d / "sim" / "tracks.csv"), "--model", "sailboat_pitch", "--seed", str(i), "--no-progress",
              "--out", str(d / "fit")])
        s = json.loads((d / "fit" / "summary.json").read_text())
        lo_f, hi_f = s["phenomenon"]["visible_band_hz"]
        eta = np.loadtxt(d / "sim" / "truth_force.csv", delimiter=",", skiprows=1)[:, 4]
        E = np.fft.rfft(eta)
        f = np.fft.rfftfreq(len(eta), 0.1)
        E[(f < lo_f) | (f > hi_f)] = 0
        hs_vis = 4 * np.fft.irfft(E, n=len(eta)).std()
        q = s["parameters"]["wave_height_significant"]
        qh = s["parameters"]["jonswap_hs"]
        rows.append({"covered_visible": q["q05"] <= hs_vis <= q["q95"], "covered_jonswap_hs": qh["q05"] <= 1.0 <= qh["q95"],
                     "omega0_covered": s["parameters"]["omega0"]["q05"] <= 2.0944 <= s["parameters"]["omega0"]["q95"]})
        print(f"wave {i + 1}/{n_sims}", rows[-1], file=sys.stderr)
    return rows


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


def cdip(tmp: Path):
    import h5netcdf

    from vida_bayes.cards import load_card
    from vida_bayes.simulate._card import write_simulation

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
    _run(["fit", str(tmp / "cdip_sim" / "tracks.csv"), "--model", str(card_path), "--no-progress", "--out", str(tmp / "cdip_fit")])
    s = json.loads((tmp / "cdip_fit" / "summary.json").read_text())
    return {
        "segment_s": float(len(zs) / rate), "duration_s": duration,
        "hs_buoy": [float(hs_buoy.min()), float(hs_buoy.max())], "tp_buoy": [float(tp_buoy.min()), float(tp_buoy.max())],
        "hs_4std_record": float(4 * zs.std()),
        "hs": s["parameters"]["wave_height_significant"], "tp": s["parameters"]["wave_period_peak"],
        "jonswap_hs": s["parameters"]["jonswap_hs"], "jonswap_tp": s["parameters"]["jonswap_tp"],
        "visible_band_hz": s["phenomenon"]["visible_band_hz"],
    }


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
        lines = lines + [f"Command: `{cmd}` ({time.strftime('%Y-%m-%d')}, {time.perf_counter() - t0:.0f} s on the 2-core machine)."]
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
            f"true V(t) inside the 90 % band at {np.median([r['inside_band'] for r in w]):.2f} of time samples (median over simulations, "
            f"range {min(r['inside_band'] for r in w):.2f}–{max(r['inside_band'] for r in w):.2f})."])
    if n_wave:
        v = waves(n_wave, tmp)
        write("waves", [
            f"**Waves** ({n_wave} simulated boats, sailboat_pitch card, JONSWAP H_s = 1 m, T_p = 6 s, 120 s at 10 fps): "
            f"90 % interval of H_s (over the hull's visible band) covers the band-limited truth in "
            f"{np.mean([r['covered_visible'] for r in v]):.2f}; the JONSWAP H_s parameter covers 1 m in "
            f"{np.mean([r['covered_jonswap_hs'] for r in v]):.2f}; omega0 covered in {np.mean([r['omega0_covered'] for r in v]):.2f} "
            f"(binomial sd {np.sqrt(0.09 / n_wave):.2f})."])
    if "--cdip" in args and (DATA / "cdip067_waves.nc").is_file():
        c = cdip(tmp)
        write("cdip", [
            "**Real waves** (CDIP 067 buoy, longest segment without the gap: "
            f"{c['segment_s']:.0f} s, first {c['duration_s']:.0f} s used, driving a simulated 150 m ship pitching at 0.6 rad/s, "
            f"its mast angle fitted with a JONSWAP wave card):", "",
            "| quantity | posterior 5 % / 50 % / 95 % | buoy's own | from the record |", "|---|---|---|---|",
            f"| H_s over the hull's visible band {c['visible_band_hz'][0]:.3f}–{c['visible_band_hz'][1]:.3f} Hz (m) | "
            f"{c['hs']['q05']:.2f} / {c['hs']['q50']:.2f} / {c['hs']['q95']:.2f} | {c['hs_buoy'][0]:.2f}–{c['hs_buoy'][1]:.2f} | 4 std(eta) = {c['hs_4std_record']:.2f} |",
            f"| JONSWAP H_s (m) | {c['jonswap_hs']['q05']:.2f} / {c['jonswap_hs']['q50']:.2f} / {c['jonswap_hs']['q95']:.2f} | | |",
            f"| peak period (s) | {c['tp']['q05']:.1f} / {c['tp']['q50']:.1f} / {c['tp']['q95']:.1f} | {c['tp_buoy'][0]:.1f}–{c['tp_buoy'][1]:.1f} | |",
            f"| JONSWAP T_p (s) | {c['jonswap_tp']['q05']:.1f} / {c['jonswap_tp']['q50']:.1f} / {c['jonswap_tp']['q95']:.1f} | | |", ""])
    for path in written:
        print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
