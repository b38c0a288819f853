"""``vida export --usd`` as a function: a fit's posterior phenomenon draws as a USD stage."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from .._errors import VidaInputError
from ..synthesis._fit import read_fit, select_draws

_VAR = {"wind": "wind_speed", "waves": "eta"}


def export_usd(fit_dir, out, *, draws: int = 20, seed: int = 0, command=None) -> dict:
    """Write the posterior draws of a fit's wind ``V(t)`` or elevation ``eta(t)`` to a USD file.

    Parameters
    ----------
    fit_dir : path
        Fit folder with a phenomenon (``phenomenon.nc``).
    out : path
        The file to write; ``.usdc`` (binary), ``.usda`` (text) or ``.usd``.
    draws : int
        Posterior draws to export, chosen with ``seed`` exactly as ``vida synth``
        chooses them (same ``--draws`` and ``--seed``, same draws).
    seed : int

    Returns
    -------
    dict
        What was written: ``path``, ``phenomenon``, ``attribute``, ``phenomenon_draws``,
        ``n_samples``, ``fps``, ``t_start``.  The stage's layout is in
        :mod:`vida_bayes.synthesis.usd`.
    """
    from ..synthesis.usd import require_pxr, write_phenomenon

    require_pxr()  # fail before reading anything when usd-core is missing
    out = Path(out)
    if out.suffix not in (".usd", ".usda", ".usdc"):
        raise VidaInputError(f"--out: '{out}' must end in .usdc, .usda or .usd")
    if out.is_dir():
        raise VidaInputError(f"--out: '{out}' is a folder; give a file name ending in .usdc")
    from ..fit.load import read_summary

    summary = read_summary(Path(fit_dir))
    kind = (summary.get("phenomenon") or {}).get("kind")
    if kind not in _VAR:
        card = summary.get("model", {}).get("card", "?")
        raise VidaInputError(f"fit folder '{fit_dir}' has no wind or wave phenomenon (its card '{card}' models none); "
                             "nothing to export")
    fit = read_fit(fit_dir, kind)
    idx = select_draws(fit.n_draws, int(draws), seed)
    every = np.asarray(fit.phenomenon[_VAR[kind]].values, dtype=float)
    inp = fit.summary.get("input", {})
    prov = {"command": " ".join(command) if command else None, "vida_bayes": __version__, "fit_dir": str(Path(fit_dir)),
            "input_path": inp.get("path"), "input_sha256": inp.get("sha256"),
            "card": fit.summary.get("model", {}).get("card"), "fit_seed": fit.summary.get("seed"),
            "seed": int(seed), "phenomenon": kind, "phenomenon_draws": idx.tolist(), "fps": fit.fps,
            "t_start": fit.t_start}
    write_phenomenon(out, kind, every[idx], every, idx, fit.t_start, fit.dt, prov)
    return {"path": str(out), "phenomenon": kind, "attribute": "windSpeed" if kind == "wind" else "eta",
            "phenomenon_draws": idx.tolist(), "n_samples": fit.n, "fps": fit.fps, "t_start": fit.t_start}
