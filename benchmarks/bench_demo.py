"""Benchmark of `vida demo`: the whole pipeline's wall time from a fresh clone-like directory.

Run:  python benchmarks/bench_demo.py [--make] [--keep DIR] [--out reports/bench_demo.md]

The repository's committed tree (``git clone`` of this checkout, so no
untracked or ignored files: no ``demo_output``, no caches) is cloned into a
temporary folder and the demo is run there:

* default: ``vida demo --out demo_output`` with this checkout's ``.venv``
  Python, importing the clone's code (``PYTHONPATH`` = the clone);
* ``--make``: ``make demo`` in the clone, which also creates the clone's own
  ``.venv`` and installs the project (the wall time then includes that).

The demo's printed output (its stage times and its truth-vs-interval table)
and the wall time are written to ``--out`` (Markdown).  ``--keep DIR`` keeps
the clone there (its ``demo_output`` is what ``reports/demo/`` is copied from).
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(make: bool, keep: str | None) -> dict:
    tmp = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="vida_bench_demo_"))
    if tmp.exists() and any(tmp.iterdir()):
        raise SystemExit(f"{tmp} exists and is not empty")
    try:
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(tmp)], check=True)
        commit = subprocess.run(["git", "-C", str(tmp), "rev-parse", "--short", "HEAD"], check=True,
                                capture_output=True, text=True).stdout.strip()
        env = dict(os.environ)
        if make:
            cmd = ["make", "demo"]
        else:
            env["PYTHONPATH"] = str(tmp)
            cmd = [str(ROOT / ".venv" / "bin" / "python"), "-c",
                   "import sys; from vida_bayes.cli import main; sys.exit(main(['demo', '--out', 'demo_output']))"]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        return {"cmd": " ".join(cmd if make else ["vida", "demo", "--out", "demo_output"]), "rc": p.returncode,
                "wall": wall, "stdout": p.stdout, "stderr": p.stderr, "commit": commit, "dir": str(tmp)}
    finally:
        if not keep:
            shutil.rmtree(tmp, ignore_errors=True)


def write_md(res: dict, path: Path, argv) -> None:
    lines = [f"<!-- produced by: python benchmarks/bench_demo.py {' '.join(argv)} -->",
             "# `vida demo` benchmark", "",
             f"Fresh clone of commit `{res['commit']}`; command `{res['cmd']}` "
             f"({'creates the venv and installs the project first' if 'make' in res['cmd'] else 'existing venv, clone code'}).",
             "", f"**Wall time: {res['wall']:.0f} s** ({res['wall'] / 60:.1f} min), exit status {res['rc']}, "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {dt.date.today().isoformat()}.", "",
             "Printed output (stdout; progress bars are off when not on a TTY):", "", "```"]
    out = res["stdout"].strip().splitlines()
    lines += [ln.replace(res["dir"], "<clone>") for ln in out if "pip" not in ln.lower()]
    lines.append("```")
    if res["rc"] != 0:
        lines += ["", "stderr (last 30 lines):", "", "```", *res["stderr"].strip().splitlines()[-30:], "```"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--make", action="store_true", help="run `make demo` (creates the clone's .venv)")
    ap.add_argument("--keep", help="clone into this (new or empty) folder and keep it")
    ap.add_argument("--out", default=str(ROOT / "reports" / "bench_demo.md"), help="Markdown file to write")
    args = ap.parse_args(argv)
    res = run(args.make, args.keep)
    write_md(res, Path(args.out), sys.argv[1:] if argv is None else argv)
    print(f"vida demo: {res['wall']:.1f} s wall, exit {res['rc']}; wrote {args.out}")
    return 0 if res["rc"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
