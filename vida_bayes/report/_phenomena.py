"""Report sections for the phenomena (wind from a tree, waves from a boat).

Registered with :func:`~vida_bayes.report.sections.register_phenomenon`; they
read ``phenomenon.nc`` from the fit folder and the summaries in ``summary.json``.
"""
from __future__ import annotations

import numpy as np

from . import _style as S
from ._section import Section, figure_entry, fmt, interval_text, register_phenomenon


def _dataset(ctx):
    import xarray as xr  # heavy (~1 s): imported when a phenomenon section is built

    path = ctx.fit.path / ctx.summary["phenomenon"]["file"]
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _series_figure(ctx, t, draws, name, ylabel, title, extra=None):
    rows = 2 if extra is not None else 1
    fig, axes = S.figure(rows, 1, height=3.2 * rows)
    axes = np.atleast_1d(axes)
    S.band(axes[0], t, draws, S.POST, f"{ylabel} draws", lw=0.9)
    axes[0].set_ylabel(ylabel)
    axes[0].set_title(title)
    axes[0].set_xlim(t[0], t[-1])
    if extra is not None:
        t2, d2, lab2, title2 = extra
        S.band(axes[1], t2, d2, S.FORCE, lab2, lw=0.9)
        axes[1].set_ylabel(lab2)
        axes[1].set_title(title2)
        axes[1].set_xlim(t2[0], t2[-1])
    axes[-1].set_xlabel("time t (s)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2)
    return S.save(fig, ctx.figdir, name)


@register_phenomenon("wind")
def wind_section(ctx) -> Section:
    ds = _dataset(ctx)
    t = np.asarray(ds["t"].values)
    fig = _series_figure(
        ctx, t, np.asarray(ds["wind_speed"].values), "wind", "V (m/s)",
        "Wind speed V(t) = sqrt(max(u, 0)/κ): median, 50 % and 90 % bands",
        extra=(t, np.asarray(ds["wind_shape"].values), "V / mean(V)",
               "Scale-free gust shape V(t)/mean(V): needs no drag, size or pixel scale"),
    )
    p = ctx.summary["parameters"]
    reading = [
        f"The mean wind speed is {interval_text(p['wind_mean_speed'])} m/s and the turbulence intensity "
        f"{interval_text(p['wind_turbulence_intensity'])}.",
        "Most of the spread in m/s comes from the wind scale κ (drag, branch size, wood, pixel scale: the card's priors); "
        "the lower panel's shape of the gusts is known much better.",
    ]
    return Section("phenomenon", "The wind", reading, [figure_entry(fig, "wind speed bands")])


@register_phenomenon("waves")
def waves_section(ctx) -> Section:
    ds = _dataset(ctx)
    t = np.asarray(ds["t"].values)
    fig = _series_figure(ctx, t, np.asarray(ds["eta"].values), "waves", "η (m)",
                         "Wave elevation η(t) at the boat over the band the hull sees: median, 50 % and 90 % bands")
    p = ctx.summary["parameters"]
    band = ctx.summary["phenomenon"].get("visible_band_hz", [float("nan")] * 2)
    reading = [
        f"The significant wave height is {interval_text(p['wave_height_significant'])} m, the peak period "
        f"{interval_text(p['wave_period_peak'])} s and the wavelength {interval_text(p['wave_length_peak'])} m.",
        f"These hold for the waves the hull responds to ({fmt(band[0], 3)}–{fmt(band[1], 3)} Hz); "
        "longer swell barely moves a small boat, so there the elevation is only its prior.",
    ]
    return Section("phenomenon", "The waves", reading, [figure_entry(fig, "wave elevation bands")])
