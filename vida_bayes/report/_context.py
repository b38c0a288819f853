"""Everything a report section needs, loaded and checked once.

The fit folder comes from :func:`vida_bayes.fit.load.load_fit`; the tracked
signal is read again from the tracks file named in ``summary["input"]["path"]``
(the report shows the whole record, invalid frames included, which the fit
folder does not keep).  Posterior draws used for bands are a fixed-seed
subsample (:data:`N_BAND_DRAWS`), so that figures cost milliseconds and a
report is reproducible.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import sha256_file
from ..fit.load import load_fit
from ..tracks_io import read_signal, read_table

#: Posterior draws used to draw bands of spectra (the force bands use the fit's force draws).
N_BAND_DRAWS = 200


@dataclass
class ReportContext:
    """What the section builders read.

    Attributes
    ----------
    fit : FitFolder
    summary : dict
    method : str
        ``"bayes"`` or ``"paper"``.
    units : str
        Signal units (``summary["model"]["signal_units"]``); forces are units/s².
    signal : vida_bayes.tracks_io.Signal
        The tracked signal, whole record.
    t, y : ndarray
        Times (s) and samples of the segment the fit used.
    dt : float
    theta : ndarray (S, D) or None
        Subsampled posterior draws in the sampled coordinates.
    paper_spectrum, paper_force : dict of ndarray
        ``paper_spectrum.csv`` / ``paper_force.csv`` columns.
    sidecar : dict or None
        ``tracks.json`` next to the tracks file, when present.
    warnings : list of str
        Problems the report itself found (shown with the fit's warnings).
    figdir : Path
        Where figures are written (inside the staged output folder).
    """

    fit: object
    summary: dict
    method: str
    units: str
    signal: object
    t: np.ndarray
    y: np.ndarray
    dt: float
    theta: np.ndarray | None
    paper_spectrum: dict
    paper_force: dict
    sidecar: dict | None
    figdir: Path
    warnings: list = field(default_factory=list)

    @property
    def force_units(self) -> str:
        return f"{self.units}/s²"

    @property
    def bayes(self) -> bool:
        return self.method == "bayes"

    def param(self, name: str) -> dict:
        return self.summary["parameters"][name]


def _read_csv(path: Path) -> dict:
    if not path.is_file():
        raise VidaInputError(f"'{path}' is missing from the fit folder; rerun 'vida fit'")
    table = read_table(path)
    table.pop("__header__")
    return table


def _sidecar(tracks: Path) -> dict | None:
    side = tracks.with_suffix(".json")
    if not side.is_file():
        return None
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, OSError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def load_context(fit_dir, figdir: Path, n_band_draws: int = N_BAND_DRAWS, seed: int = 0) -> ReportContext:
    """Load a fit folder and its input for a report.

    Raises
    ------
    VidaInputError
        Not a fit folder, another tool's or a newer format, or the tracks file
        the fit read no longer exists.
    """
    fit = load_fit(fit_dir)
    summary = fit.summary
    method = summary.get("method")
    if method not in ("bayes", "paper"):
        raise VidaInputError(f"'{fit_dir}': unknown fit method {method!r} in summary.json; rerun 'vida fit'")
    sfile = Path(fit_dir) / "summary.json"
    for key in ("f0", "omega0"):
        value = summary["paper"].get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise VidaInputError(f"'{sfile}' lacks 'paper.{key}' (a number); rerun 'vida fit'")
    if method == "bayes":
        fit.force_draws()  # a damaged force_draws.nc is found now, before any figure is drawn
    inp = summary.get("input") or {}
    tracks = Path(inp.get("path") or "")
    if not inp.get("path") or not tracks.is_file():
        raise VidaInputError(
            f"the fit's data file '{tracks}' no longer exists; put it back at that path, "
            "or rerun 'vida fit' on the moved file and report that fit folder"
        )
    warnings = []
    if inp.get("sha256") and sha256_file(tracks) != inp["sha256"]:
        warnings.append(
            f"the tracks file '{tracks}' changed since the fit (SHA-256 differs): the input figure shows the new file, "
            "the spectra the fitted one; rerun 'vida fit'"
        )
    signal = read_signal(tracks, column=inp.get("signal"))
    a, b = inp.get("segment", [0, signal.n_rows])
    dt = float(inp.get("dt", signal.dt))
    if fit.model is not None:
        y = np.asarray(fit.model.y, dtype=float)
        t = np.asarray(fit.idata.constant_data["t"].values, dtype=float)
    else:
        y = np.asarray(signal.y_all[a:b], dtype=float)
        t = np.asarray(signal.t_all[a:b], dtype=float)
    theta = None
    if fit.theta is not None:
        rng = np.random.default_rng(seed)
        s = fit.theta.shape[0]
        idx = np.sort(rng.choice(s, size=min(n_band_draws, s), replace=False))
        theta = fit.theta[idx]
    units = summary.get("model", {}).get("signal_units") or "signal"
    return ReportContext(
        fit=fit,
        summary=summary,
        method=method,
        units=units,
        signal=signal,
        t=t,
        y=y,
        dt=dt,
        theta=theta,
        paper_spectrum=_read_csv(fit.path / "paper_spectrum.csv"),
        paper_force=_read_csv(fit.path / "paper_force.csv"),
        sidecar=_sidecar(tracks),
        figdir=figdir,
        warnings=warnings,
    )
