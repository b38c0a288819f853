"""``vida fit`` as a function: read a tracks file, fit, write the fit folder."""
from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import atomic_path, sha256_file, write_json_atomic, write_text_atomic
from .._outputs import check_output_folder, output_lock, staged_output_dir
from ..cards import Card, load_card
from ..priors import Prior
from ..tracks_io import read_signal
from . import results as R
from .criticism import CRITICISM_FILE, criticise_fit
from .force import force_draws as _force_draws
from .run import FitResult, RestSpec, check_record, check_record_memory, fit_signal


def _with_f0_range(card: Card, f0_range) -> Card:
    lo, hi = f0_range
    if not (0 < lo < hi):
        raise VidaInputError(f"--f0-range: need 0 < LOW < HIGH (Hz), got {lo:g},{hi:g}")
    priors = dict(card.priors)
    priors["omega0"] = Prior("omega0", "loguniform", 2 * np.pi * lo, 2 * np.pi * hi)
    return dataclasses.replace(card, priors=priors)


def parse_rest(text: str | None) -> RestSpec | None:
    """``--rest X`` (known rest position) or ``--rest X,SD`` (normal prior), signal units."""
    if text is None:
        return None
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise VidaInputError(f"--rest: expected X or X,SD (numbers), got {text!r}") from None
    if not all(np.isfinite(parts)):
        raise VidaInputError(f"--rest: expected finite numbers X or X,SD, got {text!r}")
    if len(parts) == 1:
        return RestSpec(kind="fixed", value=parts[0])
    if len(parts) == 2 and parts[1] > 0:
        return RestSpec(kind="normal", value=parts[0], sd=parts[1])
    raise VidaInputError(f"--rest: expected X or X,SD with SD > 0, got {text!r}")


def write_fit_folder(result: FitResult, out, signal=None, n_force_draws: int = 200, command=None, seed=0,
                     fps_override=None) -> dict:
    """Write every file of a fit folder and return ``summary``.

    The folder is staged complete and swapped in whole
    (:func:`vida_bayes._outputs.staged_output_dir`): no file of an earlier fit in
    ``out`` survives, and a reader never sees a mixture of two fits.
    """
    model = result.model
    t = signal.t if signal is not None else np.arange(model.n) * model.dt
    summary = summary_header(result, signal, t, command=command, seed=seed, fps_override=fps_override)
    spec_csv, force_csv = R.paper_tables(result.paper, t)
    with staged_output_dir(out) as stage:
        write_text_atomic(stage / "paper_spectrum.csv", spec_csv)
        write_text_atomic(stage / "paper_force.csv", force_csv)
        if result.method == "paper":
            summary["parameters"] = R.paper_parameters(result.paper)
        else:
            _write_posterior_files(result, stage, summary, t, n_force_draws, seed)
        write_json_atomic(stage / "summary.json", summary)
    return summary


def summary_header(result: FitResult, signal, t, command=None, seed=0, fps_override=None) -> dict:
    """``summary.json``'s description of the fit: method, card, input record, paper estimate, provenance."""
    model, paper = result.model, result.paper
    summary = {
        "format_version": R.FORMAT_VERSION,
        "tool": "vida_bayes",
        "method": result.method,
        "model": {
            "card": model.card.name,
            "path": str(model.card.path) if model.card.path else None,
            "signal_units": model.card.signal_units,
            "n_knots": model.n_knots,
            "knots_hz": model.knots_hz.tolist(),
            "damping_prior_on": model.card.damping,
            "likelihood": "Whittle, 10% cosine taper, first aliases",
        },
        "input": {
            "path": signal.path if signal is not None else None,
            "sha256": sha256_file(signal.path) if signal is not None and signal.path else None,
            "signal": signal.column if signal is not None else None,
            "n_samples": int(model.n),
            "dt": model.dt,
            "fps": 1.0 / model.dt,
            "duration_s": model.n * model.dt,
            "segment": list(signal.segment) if signal is not None else [0, model.n],
            "t_start": float(t[0]),
            "n_rows": signal.n_rows if signal is not None else model.n,
            "n_invalid": signal.n_invalid if signal is not None else 0,
            "fps_override": fps_override,
            # what binds the card's phenomenon to the record: load_fit rebuilds the fit's model from them
            "rest": dataclasses.asdict(result.rest),
            "options": {k: (list(v) if isinstance(v, tuple) else v)
                        for k, v in getattr(model.phenomenon, "options", {}).items()},
        },
        "seed": int(seed),
        "paper": paper.as_dict(),
        "units": R.UNITS,
        "warnings": list(result.warnings),
        "provenance": {**R.provenance(command), "card_set": dict(model.card.overrides)},
    }
    if signal is not None and signal.n_invalid:
        summary["warnings"].append(
            f"{signal.n_invalid} of {signal.n_rows} rows are flagged invalid; the fit uses the longest valid run, "
            f"rows {signal.segment[0]}..{signal.segment[1] - 1}"
        )
    return summary


def _write_posterior_files(result: FitResult, stage: Path, summary: dict, t, n_force_draws: int, seed: int) -> None:
    """The Bayesian fit's files (posterior, force and phenomenon draws) and its part of ``summary``."""
    model = result.model
    idata = R.to_inference_data(result, t=t, attrs={"signal_column": summary["input"]["signal"] or ""})
    params = R.summarize_posterior(idata, list(R.SCALARS) + R.extra_names(model))
    summary["parameters"] = params
    lp = np.asarray(idata.posterior["log_force_psd"].values).reshape(-1, model.n_knots)
    summary["force_spectrum"] = {
        "knots_hz": model.knots_hz.tolist(),
        "log_psd_q05": np.percentile(lp, 5, axis=0).tolist(),
        "log_psd_q50": np.percentile(lp, 50, axis=0).tolist(),
        "log_psd_q95": np.percentile(lp, 95, axis=0).tolist(),
    }
    summary["comparison"] = R.comparison(params, result.paper)
    summary["sampler"] = R.sampler_summary(result)
    summary["warnings"] += R.diagnostic_warnings(params) + R.prior_dominance_warnings(result, params)
    criticism = criticise_fit(result)
    summary["criticism"] = criticism.as_dict()
    write_text_atomic(stage / CRITICISM_FILE, criticism.table())
    if criticism.warning:
        summary["warnings"].append(criticism.warning)
    with atomic_path(stage / "posterior.nc") as tmp:
        idata.to_netcdf(str(tmp))
    phen = model.card.phenomenon  # the bound one is model.phenomenon (NoPhenomenon for a plain card)
    n_draws = max(n_force_draws, 200 if phen is not None else 0)
    if n_draws > 0:
        idx, theta, force = write_force_draws(result, stage / "force_draws.nc", n_draws, t, seed)
        summary["force_draws"] = {"file": "force_draws.nc", "n_draws": int(n_draws), "units": "signal/s^2"}
    if phen is not None:
        summary["phenomenon"], extra = write_phenomenon(result, stage / "phenomenon.nc", idx, theta, force, t, seed)
        params.update(extra)


def select_draws(result: FitResult, n: int, rng) -> np.ndarray:
    """Indices into the flattened posterior, spread evenly (``n`` <= number of draws)."""
    total = result.theta.shape[0] * result.theta.shape[1]
    if n > total:
        raise VidaInputError(f"--force-draws {n} exceeds the {total} posterior draws; ask for fewer")
    return np.sort(rng.choice(total, size=n, replace=False))


def write_force_draws(result: FitResult, path, n: int, t, seed: int = 0) -> None:
    """Write ``n`` exact posterior draws of ``u(t)`` to NetCDF (``draw`` × ``time``)."""
    import xarray as xr

    rng = np.random.default_rng([seed, 7])
    idx = select_draws(result, n, rng)
    theta = result.flat_theta()[idx]
    fmean = result.force_mean.ravel()[idx]
    u = _force_draws(result.model, theta, fmean, rng=rng)
    ds = xr.Dataset(
        {
            "u": (("draw", "time"), u, {"units": "signal/s^2", "long_name": "force per unit mass"}),
            "posterior_index": (("draw",), idx),
            "omega0": (("draw",), np.exp(theta[:, 0])),
            "gamma": (("draw",), np.exp(theta[:, 1])),
            "force_mean": (("draw",), fmean),
        },
        coords={"t": (("time",), np.asarray(t, dtype=float), {"units": "s"})},
        attrs={"vida_bayes_format_version": R.FORMAT_VERSION, "seed": int(seed)},
    )
    with atomic_path(path) as tmp:
        ds.to_netcdf(str(tmp), engine="h5netcdf")
    return idx, theta, u


def write_phenomenon(result: FitResult, path, idx, theta, force, t, seed: int = 0):
    """The phenomenon's draws (NetCDF) and the summaries of its scalars."""
    import xarray as xr

    phen = result.model.phenomenon
    rng = np.random.default_rng([seed, 11])
    data, coords, scalars, units = phen.derive(result, idx, theta, force, t, rng)
    coords = {"t": (("time",), np.asarray(t, dtype=float), {"units": "s"}), **coords}
    attrs = {"kind": phen.kind, "vida_bayes_format_version": R.FORMAT_VERSION}
    if phen.kind == "waves":
        attrs.update({"axis": phen.axis, "wave_direction_deg": float(phen.table.get("wave_direction_deg", 0.0)),
                      # netCDF attributes cannot be None: 0 stands for deep water
                      "water_depth_m": float(phen.water_depth or 0.0)})
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    with atomic_path(path) as tmp:
        ds.to_netcdf(str(tmp), engine="h5netcdf")
    params = {}
    for name, draws in scalars.items():
        params[name] = R.draw_summary(draws)
    info = {"kind": phen.kind, "file": path.name, "n_draws": int(len(idx)), "units": units,
            "note": "summaries from independent posterior draws: r_hat is not defined, ess_bulk counts the draws"}
    if phen.kind == "waves":
        info.update({"axis": phen.axis, "wave_direction_deg": attrs["wave_direction_deg"],
                     "water_depth_m": phen.water_depth,
                     "visible_band_hz": phen.visible_band_hz})
    return info, params


def fit_tracks(
    tracks,
    out=None,
    *,
    card="generic_oscillator",
    signal: str | None = None,
    method: str = "bayes",
    fps: float | None = None,
    seed: int = 0,
    force_draws: int = 200,
    rest: str | RestSpec | None = None,
    f0_range=None,
    progress: bool = False,
    command=None,
    reference_wind=None,
):
    """Fit a tracked signal (the Python face of ``vida fit``).

    Parameters
    ----------
    tracks : str or Path
        Tracks CSV (columns ``t``, ``x0``, ``y0``, ``ok0``, ...; see the README's "Files").
    out : str or Path, optional
        Fit folder to write; nothing is written when omitted.
    card : str, Path or Card
        Model card (name in ``models/`` or path).
    signal : str, optional
        Column to fit (default ``angle`` if present, else ``x0``).
    method : {"bayes", "paper"}
    fps : float, optional
        Override the time stamps with this frame rate.
    seed : int
    force_draws : int
        Number of posterior force draws to write.
    rest : str or RestSpec, optional
        Rest position ``X`` or ``X,SD`` (signal units).
    f0_range : (float, float), optional
        Replace the card's prior on ``omega0`` by log-uniform over this range (Hz).

    Returns
    -------
    (FitResult, dict)
        The result and the summary (``None`` when ``out`` is not given).
    """
    if out is not None:
        # before the work: an unusable --out is found now, not after the fit
        check_output_folder(out, inputs=[tracks, None if isinstance(card, Card) else card])
    with output_lock(out) if out is not None else contextlib.nullcontext():
        return _fit_locked(tracks, out, card, signal, method, fps, seed, force_draws, rest, f0_range, progress,
                           command, reference_wind)


def _fit_locked(tracks, out, card, signal, method, fps, seed, force_draws, rest, f0_range, progress, command,
                reference_wind):
    card_obj = card if isinstance(card, Card) else load_card(card)
    if f0_range is not None:
        card_obj = _with_f0_range(card_obj, f0_range)
    sig = read_signal(tracks, column=signal, fps=fps)
    if f0_range is not None:  # the range asked for is used as given: a record too short for it is refused
        check_record(card_obj, len(sig.y), sig.dt)
    check_record_memory(card_obj, len(sig.y))  # (fit_signal checks again; here it comes before the work)
    rest_spec = parse_rest(rest) if isinstance(rest, str) or rest is None else rest
    if force_draws < 0:
        raise VidaInputError("--force-draws must be >= 0")
    if reference_wind is not None:
        mean, sd = reference_wind
        if not (mean > 0 and sd > 0):
            raise VidaInputError(f"--reference-wind: mean and SD must be positive (m/s), got {mean:g},{sd:g}")
    result = fit_signal(sig.y, sig.dt, card_obj, method=method, seed=seed, progress=progress, rest=rest_spec,
                        options={"reference_wind": reference_wind})
    summary = None
    if out is not None:
        summary = write_fit_folder(result, Path(out), signal=sig, n_force_draws=force_draws, command=command, seed=seed,
                                   fps_override=fps)
    return result, summary
