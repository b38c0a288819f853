"""What ``vida synth`` reads from a fit folder: the frame grid, the observed signal and the phenomenon draws."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from ..fit.load import read_summary
from ..tracks_io import read_signal

_FIX = {
    "wind": "fit a tree with a wind card (e.g. 'vida fit TRACKS --model cantilever_tree')",
    "waves": "fit a boat with a wave card (e.g. 'vida fit TRACKS --model sailboat_pitch')",
}


@dataclass
class FitInputs:
    """The parts of a fit folder a scene needs.

    Attributes
    ----------
    path : Path
    summary : dict
    n, dt, fps, t_start : the fit's sample grid (``t = t_start + k dt``, ``k < n``).
    kind : str
        ``"wind"`` or ``"waves"``.
    phenomenon : xarray.Dataset
        ``phenomenon.nc``, loaded (``draw`` x ``time``).
    force : xarray.Dataset or None
        ``force_draws.nc``, loaded.
    y_obs : ndarray (n,) or None
        The observed signal the fit used.
    """

    path: Path
    summary: dict
    n: int
    dt: float
    fps: float
    t_start: float
    kind: str
    phenomenon: object
    force: object = None
    y_obs: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def n_draws(self) -> int:
        return int(self.phenomenon.sizes["draw"])


def _open(path: Path):
    import xarray as xr  # heavy (~1 s): imported when a fit folder is read, not by the parser

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except Exception as exc:  # corrupt or not NetCDF
        raise VidaInputError(f"'{path}' cannot be read as NetCDF ({exc.__class__.__name__}); rerun the step that wrote it") from None


def _observed(path: Path, summary: dict, n: int):
    post = path / "posterior.nc"
    if post.is_file():
        try:
            import arviz as az  # heavy (~2 s), as xarray above

            y = np.asarray(az.from_netcdf(str(post)).observed_data["y"].values, dtype=float).ravel()
            if y.size == n:
                return y
        except Exception:  # fall back to the tracks file below
            pass
    inp = summary.get("input", {})
    tracks, col = inp.get("path"), inp.get("signal")
    if tracks and col and Path(tracks).is_file():
        try:
            sig = read_signal(tracks, column=col)
            if sig.y.size == n:
                return np.asarray(sig.y, dtype=float)
        except VidaInputError:
            pass
    return None


def read_fit(fit_dir, need: str) -> FitInputs:
    """Read and check a fit folder for a scene that needs phenomenon ``need`` ("wind" or "waves").

    The files are read as one version of the folder, even while a refit swaps a new one in.
    """
    from .._outputs import reading_folder

    with reading_folder(fit_dir):
        return _read_fit(Path(fit_dir), need)


def _read_fit(path: Path, need: str) -> FitInputs:
    sfile = path / "summary.json"
    summary = read_summary(path)
    try:
        inp = summary["input"]
        n, dt = int(inp["n_samples"]), float(inp["dt"])
        fps = float(inp.get("fps") or 1.0 / dt)
        t_start = float(inp.get("t_start") or 0.0)
    except (KeyError, TypeError, ValueError):
        raise VidaInputError(f"'{sfile}' has no usable 'input' section (n_samples, dt); rerun 'vida fit'") from None
    phen = summary.get("phenomenon")
    card = summary.get("model", {}).get("card", "?")
    if not phen:
        raise VidaInputError(
            f"fit folder '{path}' has no phenomenon (its card '{card}' models none), but this scene needs {need}; {_FIX[need]}"
        )
    kind = phen.get("kind")
    if kind != need:
        raise VidaInputError(f"fit folder '{path}' holds {kind}, but this scene needs {need}; {_FIX[need]}")
    pfile = path / phen.get("file", "phenomenon.nc")
    if not pfile.is_file():
        raise VidaInputError(f"fit folder '{path}' has no {pfile.name}; rerun 'vida fit'")
    ds = _open(pfile)
    var = "wind_speed" if kind == "wind" else "eta"
    if var not in ds or ds[var].dims != ("draw", "time"):
        raise VidaInputError(f"'{pfile}' has no {var}(draw, time); rerun 'vida fit'")
    if ds.sizes["time"] != n:
        raise VidaInputError(f"'{pfile}' has {ds.sizes['time']} time samples but the fit has {n}; rerun 'vida fit'")
    vals = np.asarray(ds[var].values)
    if not np.all(np.isfinite(vals)):
        raise VidaInputError(f"'{pfile}' has non-finite {var} values; rerun 'vida fit'")
    force = _open(path / "force_draws.nc") if (path / "force_draws.nc").is_file() else None
    return FitInputs(path=path, summary=summary, n=n, dt=dt, fps=fps, t_start=t_start, kind=kind,
                     phenomenon=ds, force=force, y_obs=_observed(path, summary, n))


def select_draws(n_available: int, n: int, seed: int) -> np.ndarray:
    """``n`` distinct phenomenon draws chosen with ``seed`` (sorted indices)."""
    if n < 1:
        raise VidaInputError(f"--draws must be >= 1, got {n}")
    if n > n_available:
        raise VidaInputError(f"--draws {n} exceeds the {n_available} phenomenon draws in the fit folder; ask for fewer (or refit with more draws)")
    rng = np.random.default_rng([int(seed), 11])
    return np.sort(rng.choice(n_available, size=n, replace=False))


def paired_oscillator(fit: FitInputs, idx: np.ndarray):
    """Per selected phenomenon draw, the observed object's ``(omega0, gamma)`` and how they were paired.

    Uses ``omega0``/``gamma`` in ``phenomenon.nc`` if present, else the
    ``force_draws.nc`` draw named by a ``force_draw`` index variable, else the
    force draw with the same index (the phenomenon draws are made from the
    force draws one to one).  ``None`` when there is nothing to pair with.
    """
    ds = fit.phenomenon
    if "omega0" in ds and "gamma" in ds:
        return np.asarray(ds["omega0"].values)[idx], np.asarray(ds["gamma"].values)[idx], "phenomenon.nc omega0/gamma"
    f = fit.force
    if f is None or "omega0" not in f:
        return None
    if "force_draw" in ds:
        j = np.asarray(ds["force_draw"].values, dtype=int)[idx]
        how = "force_draws.nc via phenomenon.nc force_draw"
    elif f.sizes["draw"] == ds.sizes["draw"]:
        j = idx
        how = "force_draws.nc, same draw index"
    else:
        return None
    return np.asarray(f["omega0"].values)[j], np.asarray(f["gamma"].values)[j], how
