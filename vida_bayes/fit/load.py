"""Reading a fit folder back: what ``vida report``, ``vida synth`` and calibration start from."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .results import FORMAT_VERSION


@dataclass
class FitFolder:
    """A fit folder, loaded.

    Attributes
    ----------
    path : Path
    summary : dict
        ``summary.json``.
    idata : arviz.InferenceData or None
        ``posterior.nc`` (``None`` for ``--method paper`` fits).
    model : OscillatorModel or None
        The model rebuilt from the card and the observed signal, so that
        ``model.expected_power(theta)`` and the force functions can be used.
    theta : ndarray, shape (S, D) or None
        Flattened posterior draws in the sampled coordinates.
    """

    path: Path
    summary: dict
    idata: object
    model: object
    theta: np.ndarray | None
    _force: object = field(default=None, repr=False)

    def force_draws(self):
        """The ``force_draws.nc`` dataset (xarray), or ``None`` when the fit wrote none (``--force-draws 0``).

        Raises
        ------
        VidaInputError
            ``summary.json`` lists force draws but the file is missing, unreadable or lacks ``u(draw, time)``.
        """
        if self._force is not None:
            return self._force
        f = self.path / "force_draws.nc"
        listed = bool(self.summary.get("force_draws"))
        if not f.is_file():
            if listed:
                raise VidaInputError(f"'{f}' is missing but summary.json lists force draws; rerun 'vida fit'")
            return None
        if not listed:  # a file the summary does not list belongs to no fit of this folder
            return None
        ds = open_netcdf(f)
        for name in ("u", "t", "omega0"):
            if name not in ds.variables:
                raise VidaInputError(f"'{f}' has no variable '{name}'; rerun 'vida fit'")
        if ds["u"].dims != ("draw", "time") or ds.sizes.get("draw", 0) < 1:
            raise VidaInputError(f"'{f}': 'u' must be (draw, time) with at least one draw; rerun 'vida fit'")
        self._force = ds
        return ds


def open_netcdf(path):
    """A NetCDF file of a fit folder, loaded (xarray); one-line error when it cannot be read.

    Raises
    ------
    VidaInputError
        The file is truncated, corrupt or not NetCDF.
    """
    import xarray as xr

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except Exception as exc:  # corrupt, truncated or not NetCDF: h5py, h5netcdf and xarray raise many types
        raise VidaInputError(f"'{path}' cannot be read as NetCDF ({_reason(exc)}); rerun 'vida fit'") from None


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{exc.__class__.__name__}: {text[:120]}" if text else exc.__class__.__name__


#: Keys of ``summary.json`` every reader relies on, with the type each must have.
REQUIRED_SUMMARY = {"method": str, "model": dict, "input": dict}
#: Further keys :func:`load_fit` (the report) relies on.
REQUIRED_FOR_LOAD = {"paper": dict, "parameters": dict}


def read_summary(fit_dir) -> dict:
    """``summary.json`` of a fit folder, checked: written by vida_bayes, in a format this version reads.

    Raises
    ------
    VidaInputError
        When the folder is not a fit folder, comes from another tool or a newer format version.
    """
    path = Path(fit_dir)
    if not path.is_dir():
        raise VidaInputError(f"'{path}' is not a folder; give the --out folder of 'vida fit'")
    sfile = path / "summary.json"
    if not sfile.is_file():
        raise VidaInputError(f"'{path}' is not a fit folder (no summary.json); give the --out folder of 'vida fit'")
    try:
        summary = json.loads(sfile.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise VidaInputError(f"'{sfile}' is not valid JSON ({exc.msg} at line {exc.lineno}); rerun 'vida fit'") from None
    except (UnicodeDecodeError, OSError) as exc:
        raise VidaInputError(f"'{sfile}' cannot be read as UTF-8 text ({exc.__class__.__name__}); rerun 'vida fit'") from None
    if not isinstance(summary, dict) or summary.get("tool") != "vida_bayes":
        raise VidaInputError(f"'{sfile}' was not written by vida_bayes; give the --out folder of 'vida fit'")
    version = summary.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise VidaInputError(
            f"'{path}' has fit format version {version!r}, newer than this vida_bayes understands ({FORMAT_VERSION}); upgrade vida_bayes"
        )
    _require(summary, REQUIRED_SUMMARY, sfile)
    if summary["method"] not in ("bayes", "paper"):
        raise VidaInputError(f"'{sfile}': unknown fit method {summary['method']!r}; rerun 'vida fit'")
    if not isinstance(summary["model"].get("card"), str):
        raise VidaInputError(f"'{sfile}' lacks 'model.card'; rerun 'vida fit'")
    return summary


def _require(summary: dict, keys: dict, sfile: Path) -> None:
    for key, kind in keys.items():
        if not isinstance(summary.get(key), kind):
            raise VidaInputError(f"'{sfile}' lacks '{key}' (or it is not a {kind.__name__}); rerun 'vida fit'")


def load_fit(fit_dir) -> FitFolder:
    """Load and check a fit folder written by ``vida fit``.

    Raises
    ------
    VidaInputError
        When the folder is not a fit folder, comes from another tool or a newer
        format version, or its card cannot be found.
    """
    path = Path(fit_dir)
    summary = read_summary(path)
    _require(summary, REQUIRED_FOR_LOAD, path / "summary.json")
    idata = model = theta = None
    if summary.get("method") == "bayes":
        pfile = path / "posterior.nc"
        if not pfile.is_file():
            raise VidaInputError(f"'{path}' has no posterior.nc; rerun 'vida fit'")
        import arviz as az

        try:
            idata = az.from_netcdf(str(pfile))
        except Exception as exc:  # corrupt, truncated or not NetCDF
            raise VidaInputError(f"'{pfile}' cannot be read as ArviZ InferenceData ({_reason(exc)}); rerun 'vida fit'") from None
        try:
            model, theta = _model_and_draws(idata, summary, pfile)
        except VidaInputError:
            raise
        except (KeyError, AttributeError, TypeError, ValueError) as exc:  # a group or variable missing or misshapen
            raise VidaInputError(f"'{pfile}' is not a complete vida_bayes posterior ({_reason(exc)}); rerun 'vida fit'") from None
    return FitFolder(path=path, summary=summary, idata=idata, model=model, theta=theta)


def _model_and_draws(idata, summary: dict, pfile: Path):
    """The fit's model rebuilt from the card and the observed signal (its phenomenon bound to the record as
    the fit bound it), and the flattened draws (sampled coordinates)."""
    attrs = dict(getattr(idata, "attrs", {}) or {})
    if "vida_bayes_format_version" not in attrs:
        raise VidaInputError(f"'{pfile}' was not written by vida_bayes (no format version attribute)")
    if int(attrs["vida_bayes_format_version"]) > FORMAT_VERSION:
        raise VidaInputError(f"'{pfile}' has a newer format version than this vida_bayes understands; upgrade")
    from ..card_set import card_set_from_summary, load_card_with
    from ..cards import load_card
    from .model import OscillatorModel
    from .results import extra_names
    from .run import RestSpec, build_model, fit_prior_to_record

    card_ref = summary["model"].get("path") or summary["model"]["card"]
    try:
        card = load_card(card_ref)
    except VidaInputError:
        card = load_card(summary["model"]["card"])
    card = load_card_with(card, card_set_from_summary(summary))  # the fit's --set overrides
    y = np.asarray(idata.observed_data["y"].values, dtype=float)
    dt = float(attrs["dt"])
    post = idata.posterior
    inp = summary.get("input", {})
    model = None
    if card.phenomenon is not None and "rest" in inp:
        # the phenomenon (a boat's hull and sea, a wind spectrum) shapes the force spectrum: without it the
        # model's expected periodogram and force draws are not the fit's
        rest = RestSpec(**inp["rest"])
        options = {k: (tuple(v) if isinstance(v, list) else v) for k, v in (inp.get("options") or {}).items()}
        model = build_model(y, dt, fit_prior_to_record(card, len(y), dt)[0], rest, options)
        if not all(name in post for name in extra_names(model)):
            model = None  # a folder from before the phenomenon's parameters were kept: the base model
    if model is None:
        model = OscillatorModel(y, dt, card)
    columns = [np.log(post["omega0"].values).reshape(-1, 1), np.log(post["gamma"].values).reshape(-1, 1),
               np.log(post["sigma_noise"].values).reshape(-1, 1), post["log_force_psd"].values.reshape(-1, model.n_knots)]
    physical = iter(extra_names(model))
    for name in model.names[model.n_base :]:
        values = post["x_rest"].values if name == "x_rest" else post[next(physical)].values
        columns.append((np.log(values) if name.startswith("log_") else values).reshape(-1, 1))
    return model, np.concatenate(columns, axis=1)
