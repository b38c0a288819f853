"""Reading a fit folder back: what ``vida report``, ``vida synth`` and calibration start from."""
from __future__ import annotations

import json
from dataclasses import dataclass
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

    def force_draws(self):
        """The ``force_draws.nc`` dataset (xarray), or ``None``."""
        f = self.path / "force_draws.nc"
        if not f.is_file():
            return None
        import xarray as xr

        with xr.open_dataset(f, engine="h5netcdf") as ds:
            return ds.load()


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
        raise VidaInputError(f"'{sfile}' is not valid JSON ({exc.msg}); rerun 'vida fit'") from None
    if summary.get("tool") != "vida_bayes":
        raise VidaInputError(f"'{sfile}' was not written by vida_bayes; give the --out folder of 'vida fit'")
    version = summary.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise VidaInputError(
            f"'{path}' has fit format version {version!r}, newer than this vida_bayes understands ({FORMAT_VERSION}); upgrade vida_bayes"
        )
    return summary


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
    idata = model = theta = None
    if summary.get("method") == "bayes":
        pfile = path / "posterior.nc"
        if not pfile.is_file():
            raise VidaInputError(f"'{path}' has no posterior.nc; rerun 'vida fit'")
        import arviz as az

        try:
            idata = az.from_netcdf(str(pfile))
        except Exception as exc:  # corrupt or not NetCDF
            raise VidaInputError(f"'{pfile}' cannot be read as ArviZ InferenceData ({exc.__class__.__name__})") from None
        attrs = dict(getattr(idata, "attrs", {}) or {})
        if "vida_bayes_format_version" not in attrs:
            raise VidaInputError(f"'{pfile}' was not written by vida_bayes (no format version attribute)")
        if int(attrs["vida_bayes_format_version"]) > FORMAT_VERSION:
            raise VidaInputError(f"'{pfile}' has a newer format version than this vida_bayes understands; upgrade")
        from ..cards import load_card
        from .model import OscillatorModel

        from ..card_set import card_set_from_summary, load_card_with

        card_ref = summary["model"].get("path") or summary["model"]["card"]
        try:
            card = load_card(card_ref)
        except VidaInputError:
            card = load_card(summary["model"]["card"])
        card = load_card_with(card, card_set_from_summary(summary))  # the fit's --set overrides
        y = np.asarray(idata.observed_data["y"].values, dtype=float)
        model = OscillatorModel(y, float(attrs["dt"]), card)
        post = idata.posterior
        theta = np.concatenate(
            [
                np.log(post["omega0"].values).reshape(-1, 1),
                np.log(post["gamma"].values).reshape(-1, 1),
                np.log(post["sigma_noise"].values).reshape(-1, 1),
                post["log_force_psd"].values.reshape(-1, model.n_knots),
            ],
            axis=1,
        )
    return FitFolder(path=path, summary=summary, idata=idata, model=model, theta=theta)
