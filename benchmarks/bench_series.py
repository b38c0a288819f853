"""``vida series`` on long simulated records: recovery, change detection, false alarms, throughput, interruption.

Parts (``--parts``, all by default), each on simulated records from the shipped cards:

* ``wind`` — a tree record (``cantilever_tree``) whose mean wind steps from 4 to 7 m/s halfway
  (two ``vida simulate`` records, 4 m/s then 7 m/s, end to end); windows of ``--window`` s. Reported:
  how many windows' 90 % intervals of ``wind_mean_speed`` cover their truth, and the change
  check's probability for the pair of windows across the step.
* ``f0`` — a tree record whose natural frequency drops 5 % halfway (added mass): the change
  check's probability and whether its 90 % ratio interval covers 0.95.
* ``false_alarm`` — ``--seeds`` constant-wind records (6 m/s): the share with any change listed
  (the family-wise false-alarm rate at the documented threshold).
* ``throughput`` — the ``wind`` record's windows on 1 and 2 local workers and on Dask
  ``LocalCluster`` s (started before the clock): 2 worker processes with Dask's defaults, then
  1 and 2 with the profiler off as ``docs/batches.md`` advises; wall times, the speed-ups, and
  whether the five ``series.csv`` are identical.
* ``interrupt`` — a ``vida series`` process killed (SIGKILL) after its first finished window,
  the same command rerun: whether ``series.csv`` equals the uninterrupted run's.

Usage (an idle machine: the defaults are a 1-hour record at 30 fps, 10-minute windows)::

    .venv/bin/python benchmarks/bench_series.py [--duration 3600] [--fps 30] [--window 600]
        [--seeds 20] [--parts wind f0 false_alarm throughput interrupt] [--out reports/bench_series.md] [--append]

The record is cut at half its duration, so ``--window`` should divide ``--duration / 2``.
``--append`` adds this run's sections to ``--out`` (runs of different sizes in one report).
This process runs NumPy with one BLAS thread, as the executor's workers do, so "1 worker"
is one core.  Each timing records the 1-minute load average before and after it and the CPU
seconds of this process and its children: on a shared machine the wall times alone mislead.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# one BLAS/OpenMP thread here too (set before NumPy is imported), as in the executor's workers
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from vida_bayes.cards import load_card  # noqa: E402
from vida_bayes.series import run_series  # noqa: E402
from vida_bayes.simulate import simulate_card, write_simulation  # noqa: E402
from vida_bayes.tracks_io import format_table, read_table  # noqa: E402

CARD = ROOT / "models" / "cantilever_tree.toml"
REST = "100"  # the card's [simulate] x_rest, px: passed as --rest as the card says


def _card_with(folder: Path, name: str, **subs) -> Path:
    """A copy of the tree card with ``key = value`` lines replaced (first match each)."""
    text = CARD.read_text()
    for key, value in subs.items():
        text, n = re.subn(rf"^{key}\s*=\s*[0-9.eE+-]+", f"{key} = {value}", text, count=1, flags=re.M)
        assert n == 1, key
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _half(folder: Path, card: Path, duration: float, fps: float, seed: int) -> dict:
    rec, _ = simulate_card(str(card), duration, fps, seed)
    out = folder / f"{card.stem}-{seed}"
    write_simulation(rec, out, load_card(str(card)), seed)
    return read_table(out / "tracks.csv")


def two_halves(folder: Path, first: Path, second: Path, duration: float, fps: float, seed: int) -> Path:
    """A record of ``duration`` s: ``first``'s simulation, then ``second``'s, end to end."""
    a = _half(folder, first, duration / 2, fps, 2 * seed)
    b = _half(folder, second, duration / 2, fps, 2 * seed + 1)
    header = a.pop("__header__")
    b.pop("__header__")
    cols = {h: np.concatenate([a[h], b[h]]) for h in header}
    cols["t"] = np.arange(len(cols["t"])) / fps
    path = folder / f"record-{first.stem}-{second.stem}-{seed}.csv"
    path.write_text(format_table(cols))
    return path


class Clock:
    """Wall and CPU seconds (this process and its reaped children) and the 1-minute load around a block."""

    def __enter__(self):
        self.load0 = os.getloadavg()[0]
        self.t0, self.c0 = time.perf_counter(), self._cpu()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t0
        self.cpu = self._cpu() - self.c0
        self.load1 = os.getloadavg()[0]

    @staticmethod
    def _cpu():
        import resource

        return sum(resource.getrusage(w).ru_utime + resource.getrusage(w).ru_stime
                   for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))

    def text(self):
        return f"{self.wall:.0f} s wall, {self.cpu:.0f} CPU s, load {self.load0:.1f} → {self.load1:.1f}"


#: The card the records are fitted with (``--fit-model``; the records are always simulated from the tree card).
FIT_MODEL = {"card": str(CARD)}


def _series(tracks, out, window, **kw):
    opts = {"rest": REST} if FIT_MODEL["card"] == str(CARD) else {}
    return run_series(tracks, out, card=FIT_MODEL["card"], window=window, seed=0, fit_options=opts, **kw)


def part_wind(tmp, a):
    slow, fast = _card_with(tmp, "wind4", mean_speed=4.0), _card_with(tmp, "wind7", mean_speed=7.0)
    tracks = two_halves(tmp, slow, fast, a.duration, a.fps, 1)
    with Clock() as clock:
        s = _series(tracks, tmp / "wind", a.window, jobs=a.jobs)
    half = a.duration / 2
    rows, covered = [], 0
    for w in s["windows"]:
        truth = 4.0 if w["end_s"] <= half + 1e-9 else 7.0
        p = json.loads((tmp / "wind" / w["fit_folder"] / "summary.json").read_text())["parameters"]["wind_mean_speed"]
        ok = p["q05"] <= truth <= p["q95"]
        covered += ok
        rows.append(f"| {w['window']} | {w['start_s']:g}–{w['end_s']:g} | {truth:g} | {p['q05']:.3g} | {p['q50']:.3g} | "
                    f"{p['q95']:.3g} | {'yes' if ok else 'no'} | {'yes' if w['diagnostics_ok'] else 'no'} |")
    across = [t for t in s["change_check"]["tests"] if t["quantity"] == "wind_mean_speed"
              and by_start(s, t["after_window"]) == half]
    listed = [c for c in s["changes"] if c["quantity"] == "wind_mean_speed"]
    lines = [f"Record {a.duration:g} s at {a.fps:g} fps, mean wind 4 → 7 m/s at {half:g} s, windows of {a.window:g} s "
             f"({clock.text()} on {a.jobs} local workers).", "",
             "| window | span (s) | true mean wind | q05 | q50 | q95 | covered | diagnostics ok |", "|---|---|---|---|---|---|---|---|",
             *rows, "", f"Covered in {covered} of {len(s['windows'])} windows (criterion: ≥ 5 of 6)."]
    if across:
        t = across[0]
        lines.append(f"Across the step (window {t['before_window']} → {t['after_window']}): P = {t['probability']:.4f}, "
                     f"ratio {t['ratio_q50']:.3g} [{t['ratio_q05']:.3g}, {t['ratio_q95']:.3g}] (truth 1.75); "
                     f"threshold {s['change_check']['threshold']:.4f}; listed: {bool(listed)}.")
    lines.append(f"Changes listed: {json.dumps([(c['quantity'], c['before_window'], c['after_window']) for c in s['changes']])}")
    return "\n".join(lines), tracks


def by_start(s, window):
    return next(w["start_s"] for w in s["windows"] if w["window"] == window)


def part_f0(tmp, a):
    before = _card_with(tmp, "tree_f0", mean_speed=6.0)
    after = _card_with(tmp, "tree_f0_drop", omega0=6.2832 * 0.95)
    half = a.duration / 2
    lines, covered, detected = [], 0, 0
    with Clock() as clock:
        for k in range(a.f0_seeds):
            tracks = two_halves(tmp, before, after, a.duration, a.fps, 2 + k)
            s = _series(tracks, tmp / f"f0-{k}", a.window, jobs=a.jobs)
            across = [t for t in s["change_check"]["tests"] if t["quantity"] == "f0" and by_start(s, t["after_window"]) == half]
            if not across:
                lines.append(f"| {2 + k} | no f0 test across the step (a window skipped or failed) | | | | |")
                continue
            t = across[0]
            listed = any(c["quantity"] == "f0" and c["after_window"] == t["after_window"] for c in s["changes"])
            ok = t["ratio_q05"] <= 0.95 <= t["ratio_q95"]
            covered += ok
            detected += listed
            f0s = []
            for w in s["windows"]:
                p = json.loads((tmp / f"f0-{k}" / w["fit_folder"] / "summary.json").read_text())["parameters"]["f0"]
                truth = 1.0 if w["end_s"] <= half + 1e-9 else 0.95
                f0s.append("yes" if p["q05"] <= truth <= p["q95"] else f"no ({p['q05']:.4f}–{p['q95']:.4f})")
            others = [(c["quantity"], c["before_window"], c["after_window"]) for c in s["changes"] if c is not None
                      and not (c["quantity"] == "f0" and c["after_window"] == t["after_window"])]
            lines.append(f"| {2 + k} | {t['probability']:.4f} | {'yes' if listed else 'no'} | {t['ratio_q50']:.4f} "
                         f"[{t['ratio_q05']:.4f}, {t['ratio_q95']:.4f}] | {'yes' if ok else 'no'} | "
                         f"{', '.join(f0s)} | {json.dumps(others) if others else 'none'} |")
    return "\n".join([
        f"f0 1 Hz → 0.95 Hz at {half:g} s (mean wind 6 m/s throughout), {a.f0_seeds} record(s) ({clock.text()}); "
        f"threshold {s['change_check']['threshold']:.4f}.", "",
        "| record seed | P across the step | listed | ratio [90 %] | covers 0.95 | each window's f0 interval covers its truth | other changes listed |",
        "|---|---|---|---|---|---|---|", *lines, "",
        f"Detected in {detected} of {a.f0_seeds}; the ratio's 90 % interval covers 0.95 in {covered} of {a.f0_seeds}."])


def part_false_alarm(tmp, a):
    card = _card_with(tmp, "wind6", mean_speed=6.0)
    alarms, listed, n_tests, smallest = 0, [], 0, []
    with Clock() as clock:
        for seed in range(a.seeds):
            tracks = two_halves(tmp, card, card, a.duration, a.fps, 100 + seed)
            s = _series(tracks, tmp / f"const-{seed}", a.window, jobs=a.jobs)
            alarms += bool(s["changes"])
            n_tests += s["change_check"]["n_tests"]
            listed += [(seed, c["quantity"], c["before_window"], c["after_window"], round(c["probability"], 5)) for c in s["changes"]]
            smallest += [1 - t["probability"] for t in s["change_check"]["tests"]]
            threshold = s["change_check"]["threshold"]
    smallest = np.array(smallest)
    lo, hi = _binomial_interval(alarms, a.seeds)
    return (f"{a.seeds} constant-wind records (6 m/s), {n_tests} tests in all ({clock.text()}): {alarms} series with a change "
            f"listed: family-wise false-alarm rate {alarms / a.seeds:.3f} (95 % interval {lo:.3f}–{hi:.3f}; the threshold "
            f"{threshold:.5f} bounds it by 0.05 for calibrated posteriors). Listed: {listed}. Per test, the share with "
            f"1 − P below 0.025, 0.05 and 0.25 (calibrated: 0.05, 0.10, 0.50): "
            f"{np.mean(smallest < 0.025):.3f}, {np.mean(smallest < 0.05):.3f}, {np.mean(smallest < 0.25):.3f}.")


def _binomial_interval(k: int, n: int) -> tuple[float, float]:
    """Clopper–Pearson 95 % interval of a rate ``k / n``."""
    from scipy.stats import beta

    return (0.0 if k == 0 else float(beta.ppf(0.025, k, n - k + 1)), 1.0 if k == n else float(beta.ppf(0.975, k + 1, n - k)))


def part_throughput(tmp, a, tracks):
    import dask
    from dask.distributed import Client, LocalCluster

    clocks = {}
    for jobs in (1, 2):
        with Clock() as clocks[f"{jobs} local worker(s)"]:
            _series(tracks, tmp / f"tp-{jobs}", a.window, jobs=jobs)
    # Dask's defaults, then workers set up as docs/batches.md advises for fits (the profiler off)
    for workers, profile in ((2, True), (1, False), (2, False)):
        key = f"Dask LocalCluster, {workers} worker(s), profiler {'on (default)' if profile else 'off'}"
        with dask.config.set({"distributed.worker.profile.enabled": profile}):
            with Clock() as whole:  # the Dask workers' CPU is known once they have exited: counted with the cluster's start-up
                with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
                    with Client(cluster, set_as_default=False) as client:
                        with Clock() as clocks[key]:
                            _series(tracks, tmp / f"tp-dask-{workers}-{profile}", a.window, client=client)
        clocks[key].cpu = whole.cpu
    csvs = {(d / "series.csv").read_text() for d in tmp.glob("tp-*")}
    one, two, dask_default, dask1, dask2 = clocks.values()
    lines = ["| executor | wall (s) | CPU (s) | cores busy (CPU / wall) | load before → after |", "|---|---|---|---|---|",
             *(f"| {k} | {c.wall:.1f} | {c.cpu:.1f} | {c.cpu / c.wall:.2f} | {c.load0:.1f} → {c.load1:.1f} |" for k, c in clocks.items()),
             "", f"Speed-up 1 → 2 workers (criterion ≥ 1.8×): local {one.wall / two.wall:.2f}×, Dask (profiler off) "
             f"{dask1.wall / dask2.wall:.2f}×. 2 Dask workers against 1 local worker: {one.wall / dask2.wall:.2f}× with "
             f"the profiler off, {one.wall / dask_default.wall:.2f}× with Dask's defaults (the scheduler, the nannies and "
             f"the workers' event loops share the two cores with the fits). CPU of 2 local workers over 1: "
             f"{two.cpu / one.cpu:.2f} (the workers' start-up and the extra process); the Dask CPU includes the cluster's "
             f"start-up. series.csv identical across the {len(clocks)} runs: {len(csvs) == 1}."]
    return "\n".join(lines)


def part_interrupt(tmp, a, tracks):
    ref = tmp / "int-ref"
    _series(tracks, ref, a.window, jobs=a.jobs)
    out = tmp / "int-killed"
    rest = ["--rest", REST] if FIT_MODEL["card"] == str(CARD) else []
    cmd = [sys.executable, "-m", "vida_bayes.cli", "series", str(tracks), "--window", str(a.window), "--model", FIT_MODEL["card"],
           *rest, "--seed", "0", "--jobs", str(a.jobs), "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    from vida_bayes.batch import read_records

    while proc.poll() is None and not read_records(out):
        time.sleep(0.5)
    n_before = len(read_records(out))
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:  # it had ended already (then the comparison below says so)
        pass
    proc.wait()
    rc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    same = (out / "series.csv").read_text() == (ref / "series.csv").read_text()
    return (f"Killed (SIGKILL, whole process group) with {n_before} window(s) recorded; the rerun exited {rc} and fitted "
            f"the rest; series.csv equals the uninterrupted run's: {same}.")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=3600.0)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--window", type=float, default=600.0)
    p.add_argument("--seeds", type=int, default=20, help="constant-wind records of the false_alarm part")
    p.add_argument("--f0-seeds", type=int, default=1, help="records of the f0 part (each its own seed)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--parts", nargs="+", default=["wind", "f0", "false_alarm", "throughput", "interrupt"])
    p.add_argument("--fit-model", default=str(CARD),
                   help="card the windows are fitted with (default the tree card; a lighter one for throughput alone)")
    p.add_argument("--out", default=str(ROOT / "reports" / "bench_series.md"))
    p.add_argument("--append", action="store_true", help="add this run's sections to --out instead of replacing it")
    a = p.parse_args(argv)
    FIT_MODEL["card"] = a.fit_model
    head = "" if a.append else "# vida series benchmark\n\n"
    sections = [f"{head}## Run: `{' '.join(['benchmarks/bench_series.py', *(argv or sys.argv[1:])])}`\n\n"
                f"On {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, 1-minute load "
                f"{os.getloadavg()[0]:.1f} at the start; windows fitted with {Path(a.fit_model).name}."]
    with tempfile.TemporaryDirectory(prefix="bench_series_") as d:
        tmp = Path(d)
        tracks = None
        if "wind" in a.parts or "throughput" in a.parts or "interrupt" in a.parts:
            text, tracks = part_wind(tmp, a) if "wind" in a.parts else (None, two_halves(
                tmp, _card_with(tmp, "wind4", mean_speed=4.0), _card_with(tmp, "wind7", mean_speed=7.0), a.duration, a.fps, 1))
            if text:
                sections.append("### Wind step\n\n" + text)
        if "f0" in a.parts:
            sections.append("### Natural frequency drop\n\n" + part_f0(tmp, a))
        if "false_alarm" in a.parts:
            sections.append("### False alarms\n\n" + part_false_alarm(tmp, a))
        if "throughput" in a.parts:
            sections.append("### Throughput\n\n" + part_throughput(tmp, a, tracks))
        if "interrupt" in a.parts:
            sections.append("### Interruption\n\n" + part_interrupt(tmp, a, tracks))
    not_run = [x for x in ("wind", "f0", "false_alarm", "throughput", "interrupt") if x not in a.parts]
    if not_run:
        sections.append("Not run: " + ", ".join(not_run) + ".")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    text = "\n\n".join(sections) + "\n"
    if a.append and Path(a.out).is_file():
        text = Path(a.out).read_text().rstrip("\n") + "\n\n" + text
    Path(a.out).write_text(text)
    print("\n\n".join(sections))


if __name__ == "__main__":
    main()
