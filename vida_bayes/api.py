"""The Python face of ``vida fit`` for arrays: :func:`fit_signal` and :func:`open_fit`.

:func:`fit_signal` fits a numpy array exactly as ``vida fit`` fits a tracks file (same card,
same ``--set`` overrides, same rest rule, same seed, same result) and returns a :class:`Fit`;
:func:`open_fit` reads a fit folder written by ``vida fit`` or by :meth:`Fit.save` back as the
same kind of object.  A :class:`Fit` is the fit folder, held in memory::

    import numpy as np
    import vida_bayes

    fit = vida_bayes.fit_signal(y, dt=1 / 30, card="cantilever_tree", rest=(312.0, 2.0),
                                set={"phenomenon.branch_length_px": 600})
    fit.summary()                    # one row per quantity: mean, sd, q05, q50, q95, r_hat, ess_bulk
    fit.to_inference_data()          # ArviZ InferenceData (posterior.nc)
    fit.force_draws(50)              # xarray Dataset: u(t), draw x time
    fit.phenomenon_draws(50)         # wind speed V(t) or wave elevation, with the card's phenomenon
    fit.save("my_fit")               # the folder `vida fit --out my_fit` would write
"""
from __future__ import annotations

import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

from ._errors import VidaInputError


class Fit:
    """One fitted signal: the contents of a fit folder.

    Attributes
    ----------
    path : Path
        The folder the fit's files are in (a private temporary folder until :meth:`save`).
    summary_dict : dict
        ``summary.json``: parameters, the paper's estimate, sampler diagnostics, warnings,
        provenance (with the card's ``--set`` overrides under ``card_set``).
    model : OscillatorModel or None
        The likelihood's model (signal, card, knots); ``None`` for ``method="paper"``.
    theta : ndarray, shape (S, D) or None
        Flattened posterior draws in the sampled coordinates (log omega0, log gamma,
        log sigma_noise, the log force-PSD knots, then the phenomenon's).
    """

    def __init__(self, path, summary, idata, model, theta):
        self.path = Path(path)
        self.summary_dict = summary
        self._idata = idata
        self.model = model
        self.theta = theta

    def __repr__(self) -> str:
        s = self.summary_dict
        return f"<vida_bayes.Fit card={s['model']['card']!r} method={s['method']!r} n={s['input']['n_samples']}>"

    @property
    def warnings(self) -> list:
        """The fit's warnings (as in ``summary.json``)."""
        return list(self.summary_dict.get("warnings", []))

    def summary(self):
        """A table of every quantity: one row each, columns ``mean, sd, q05, q50, q95, r_hat, ess_bulk, units``.

        Returns
        -------
        pandas.DataFrame
            Indexed by quantity (``f0`` in Hz, ``omega0`` in rad/s, ``gamma`` in 1/s, ``zeta``,
            ``sigma_noise`` and ``x_rest`` in signal units, ``force_mean`` in signal/s², and the
            phenomenon's scalars, e.g. ``wind_mean_speed`` in m/s).
        """
        import pandas as pd

        s = self.summary_dict
        units = {**s.get("units", {}), **(s.get("phenomenon", {}) or {}).get("units", {})}
        signal_units = s["model"].get("signal_units", "signal")
        rows = {}
        for name, stats in s["parameters"].items():
            row = {k: stats.get(k) for k in ("mean", "sd", "q05", "q50", "q95", "r_hat", "ess_bulk")}
            row["units"] = str(units.get(name, "")).replace("signal", signal_units)
            rows[name] = row
        return pd.DataFrame.from_dict(rows, orient="index")

    def to_inference_data(self):
        """The posterior as ArviZ InferenceData (``posterior.nc``); ``None`` for ``method="paper"``."""
        return self._idata

    def _dataset(self, name: str, n):
        import xarray as xr

        f = self.path / name
        if not f.is_file():
            return None
        with xr.open_dataset(f, engine="h5netcdf") as ds:
            ds = ds.load()
        if n is None:
            return ds
        total = ds.sizes["draw"]
        if not (isinstance(n, (int, np.integer)) and 1 <= n <= total):
            raise VidaInputError(f"n: between 1 and the {total} draws of {name}, got {n!r}; "
                                 "fit with force_draws=N for more")
        return ds.isel(draw=slice(0, int(n)))

    def force_draws(self, n: int | None = None):
        """Posterior draws of the force per unit mass ``u(t)`` (signal/s²), ``draw`` x ``time``.

        Parameters
        ----------
        n : int, optional
            How many of the stored draws (default: all; ``fit_signal(force_draws=N)`` sets how many
            are stored).

        Returns
        -------
        xarray.Dataset or None
            ``u`` with the draw's ``omega0``, ``gamma``, ``force_mean`` and index into the
            posterior; ``None`` when the fit stored no force draws.
        """
        return self._dataset("force_draws.nc", n)

    def phenomenon_draws(self, n: int | None = None):
        """Posterior draws of the card's phenomenon (wind speed in m/s, wave elevation in m, ...).

        Returns
        -------
        xarray.Dataset
            ``draw`` x ``time`` series and per-draw scalars (``phenomenon.nc``).

        Raises
        ------
        VidaInputError
            When the card has no phenomenon (e.g. ``generic_oscillator``).
        """
        ds = self._dataset("phenomenon.nc", n)
        if ds is None:
            raise VidaInputError(f"card '{self.summary_dict['model']['card']}' has no phenomenon: no phenomenon draws")
        return ds

    def save(self, folder) -> Path:
        """Write the fit folder (the files ``vida fit --out FOLDER`` writes) and use it from now on.

        Returns
        -------
        Path
            ``folder``.
        """
        from ._io import staged_output_dir

        folder = Path(folder)
        if folder.resolve() == self.path.resolve():
            return folder
        with staged_output_dir(folder) as stage:
            for item in self.path.iterdir():
                if item.is_file():
                    shutil.copy2(item, stage / item.name)
        return folder


def _rest_spec(rest):
    """``rest``: ``None``, a number (known), ``(x, sd)`` (normal prior), the CLI's text, or a RestSpec."""
    from .fit.api import parse_rest
    from .fit.run import RestSpec

    if rest is None or isinstance(rest, RestSpec):
        return rest
    if isinstance(rest, str):
        return parse_rest(rest)
    values = np.atleast_1d(np.asarray(rest, dtype=float))
    if values.size == 1:
        return RestSpec(kind="fixed", value=float(values[0]))
    if values.size == 2 and values[1] > 0:
        return RestSpec(kind="normal", value=float(values[0]), sd=float(values[1]))
    raise VidaInputError(f"rest: a position X or (X, SD) with SD > 0 (signal units), got {rest!r}")


def fit_signal(y, dt: float, card="generic_oscillator", *, rest=None, set=None, method: str = "bayes",
               seed: int = 0, f0_range=None, reference_wind=None, force_draws: int = 200,
               progress: bool = False) -> Fit:
    """Fit one evenly sampled signal, as ``vida fit`` does.

    Parameters
    ----------
    y : array_like, shape (n,)
        The signal: a tracked displacement (px) or angle (rad), in the card's signal units.
    dt : float
        Sampling period (s), e.g. ``1 / fps``.
    card : str, Path or Card
        Model card: a shipped name (``vida card list``) or a TOML path.
    rest : float, (float, float) or str, optional
        Rest position ``X`` (known) or ``(X, SD)`` (normal prior), signal units; the CLI's
        ``--rest``.  Default: the card's rule.
    set : dict, optional
        Card overrides by dotted key, the CLI's ``--set``: ``{"phenomenon.branch_length_px": 600}``.
    method : {"bayes", "paper"}
        The posterior (default) or the paper's deterministic estimator.
    seed : int
        Same seed, same result.
    f0_range : (float, float), optional
        Replace the card's prior on f0 by log-uniform over ``(LOW, HIGH)`` Hz (``--f0-range``).
    reference_wind : (float, float), optional
        ``(MEAN, SD)`` m/s, a measured mean wind speed (wind cards; ``--reference-wind``).
    force_draws : int
        Posterior draws of ``u(t)`` to keep (``--force-draws``; at least 200 with a phenomenon).
    progress : bool
        Report the sampler's progress on stderr.

    Returns
    -------
    Fit

    Raises
    ------
    VidaInputError
        On a bad card or override, a bad ``rest``, or a record the card cannot fit.
    """
    from .card_set import load_card_with
    from .fit.api import _with_f0_range, write_fit_folder
    from .fit.run import check_record
    from .fit.run import fit_signal as _fit

    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < 16 or not np.all(np.isfinite(y)):
        raise VidaInputError(f"y: a one-dimensional array of at least 16 finite samples, got shape {y.shape}")
    if not (isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0):
        raise VidaInputError(f"dt: the sampling period in seconds, > 0, got {dt!r}")
    card_obj = load_card_with(card, dict(set or {}))
    if f0_range is not None:
        card_obj = _with_f0_range(card_obj, tuple(f0_range))
        check_record(card_obj, y.size, float(dt))
    if force_draws < 0:
        raise VidaInputError("force_draws: must be >= 0")
    if reference_wind is not None and not (reference_wind[0] > 0 and reference_wind[1] > 0):
        raise VidaInputError(f"reference_wind: mean and SD must be positive (m/s), got {reference_wind!r}")
    result = _fit(y, float(dt), card_obj, method=method, seed=seed, progress=progress, rest=_rest_spec(rest),
                  options={"reference_wind": tuple(reference_wind) if reference_wind is not None else None})
    folder = Path(tempfile.mkdtemp(prefix="vida_fit_"))
    fit = None
    try:
        write_fit_folder(result, folder, n_force_draws=force_draws if method == "bayes" else 0, seed=seed,
                         command=["vida_bayes.fit_signal"])
        fit = _open(folder, fallback_model=result.model if method == "bayes" else None)
    finally:
        if fit is None:
            shutil.rmtree(folder, ignore_errors=True)
    weakref.finalize(fit, shutil.rmtree, str(folder), True)
    return fit


def _open(folder, fallback_model=None) -> Fit:
    """The fit in ``folder``, read as :func:`open_fit` reads it, so that a fit and its reload are alike.

    ``fallback_model``: the model to use when the folder's card cannot be found again (a card
    given as an object that was never a file).
    """
    from .fit.load import load_fit

    try:
        loaded = load_fit(folder)
    except VidaInputError:
        if fallback_model is None:
            raise
        from .fit.load import read_summary
        import arviz as az

        loaded = None
        summary = read_summary(folder)
        idata = az.from_netcdf(str(Path(folder) / "posterior.nc"))
        post = idata.posterior
        theta = np.concatenate([np.log(post[k].values).reshape(-1, 1) for k in ("omega0", "gamma", "sigma_noise")]
                               + [post["log_force_psd"].values.reshape(-1, fallback_model.n_knots)], axis=1)
        return Fit(folder, summary, idata, fallback_model, theta)
    return Fit(loaded.path, loaded.summary, loaded.idata, loaded.model, loaded.theta)


def open_fit(folder) -> Fit:
    """Read a fit folder (``vida fit --out`` or :meth:`Fit.save`) as a :class:`Fit`.

    Raises
    ------
    VidaInputError
        When the folder is not a fit folder, or was written by a newer format.
    """
    return _open(folder)
