"""``vida simulate``: a card's truth (or a prior draw) through the time-domain simulator."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import staged_output_dir, write_json_atomic
from ..cards import Card, load_card
from ..tracks_io import write_tracks
from . import SimulatedRecord, red_psd, simulate_oscillator, white_psd


def _psd_from_table(table: dict):
    kind = table.get("kind", "red")
    try:
        if kind == "white":
            return white_psd(float(table["level"]))
        if kind == "red":
            return red_psd(float(table["level"]), float(table["corner_hz"]), float(table["slope"]))
    except KeyError as exc:
        raise VidaInputError(f"simulate.force_psd: kind '{kind}' needs key {exc.args[0]!r}") from None
    raise VidaInputError(f"simulate.force_psd.kind: unknown kind {kind!r} (use 'white' or 'red')")


def truth_from_card(card: Card) -> dict:
    """The ``[simulate]`` table as simulator arguments."""
    sim = card.simulate
    for key in ("omega0", "sigma_noise", "force_psd"):
        if key not in sim:
            raise VidaInputError(f"card '{card.name}' has no simulate.{key}; add it or use --from-prior")
    omega0 = float(sim["omega0"])
    if "gamma" in sim:
        gamma = float(sim["gamma"])
    elif "zeta" in sim:
        gamma = 2 * float(sim["zeta"]) * omega0
    else:
        raise VidaInputError(f"card '{card.name}' needs simulate.zeta or simulate.gamma")
    if omega0 <= 0 or gamma <= 0 or float(sim["sigma_noise"]) < 0:
        raise VidaInputError("simulate: omega0 and the damping must be > 0, sigma_noise >= 0")
    return {
        "omega0": omega0,
        "gamma": gamma,
        "sigma_noise": float(sim["sigma_noise"]),
        "force_psd": _psd_from_table(sim["force_psd"]),
        "force_mean": float(sim.get("force_mean", 0.0)),
        "x_rest": float(sim.get("x_rest", 0.0)),
        "oversample": int(sim.get("oversample", 8)),
    }


def truth_from_prior(card: Card, duration: float, fps: float, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """Draw every sampled parameter from the card's prior (for calibration)."""
    from ..fit.model import OscillatorModel
    from ..fit.spectrum import knot_psd_function

    n = int(round(duration * fps))
    # the model only needs the record's geometry here
    model = OscillatorModel(np.sin(np.arange(n)), 1.0 / fps, card)
    theta = model.sample_prior(rng, 1)[0]
    p = model.unpack(theta)
    x_rest = 0.0
    if card.rest_kind != "data_mean":
        x_rest = float(card.rest_prior.sample(rng))
    return {
        "omega0": float(p["omega0"]),
        "gamma": float(p["gamma"]),
        "sigma_noise": float(p["sigma_noise"]),
        "force_psd": knot_psd_function(model.knots_hz, p["log_psd_knots"]),
        "force_mean": 0.0,
        "x_rest": x_rest,
        "oversample": int(card.simulate.get("oversample", 8)),
    }, theta


def simulate(card="generic_oscillator", duration: float = 60.0, fps: float = 30.0, seed: int = 0, from_prior: bool = False):
    """Simulate a card's oscillator: returns ``(SimulatedRecord, theta or None)``."""
    card = card if isinstance(card, Card) else load_card(card)
    if not (duration > 0 and fps > 0):
        raise VidaInputError(f"--duration and --fps must be > 0, got {duration}, {fps}")
    if duration * fps < 64:
        raise VidaInputError(f"{duration:g} s at {fps:g} fps is only {duration * fps:.0f} samples; simulate at least 64")
    rng = np.random.default_rng(seed)
    theta = None
    if card.phenomenon is not None:
        return card.phenomenon.simulate(card, duration, fps, rng, from_prior=from_prior), None
    if from_prior:
        args, theta = truth_from_prior(card, duration, fps, rng)
    else:
        args = truth_from_card(card)
    rec = simulate_oscillator(duration=duration, fps=fps, rng=rng, **args)
    if theta is not None:
        rec.extra["theta"] = theta
    return rec, theta


def write_simulation(rec: SimulatedRecord, out, card: Card, seed: int, command=None) -> None:
    """Write ``tracks.csv`` and ``truth.json`` (and ``truth_force.csv``) atomically."""
    from ..tracks_io import format_table
    from .._io import write_text_atomic

    out = Path(out)
    n = len(rec.t)
    with staged_output_dir(out) as stage:
        if card.signal == "angle":
            # a mast: base fixed, top 300 px above it, leaning by the (noisy) angle
            base_x, base_y, length = 320.0, 400.0, 300.0
            top = {"x": base_x + length * np.sin(rec.y), "y": base_y - length * np.cos(rec.y)}
            write_tracks(stage / "tracks.csv", rec.t, [top, {"x": np.full(n, base_x), "y": np.full(n, base_y)}], angle=rec.y)
        else:
            write_tracks(stage / "tracks.csv", rec.t, [{"x": rec.y, "y": np.zeros(n)}])
        cols = {"t": rec.t, "u": rec.u, "u_bandlimited": rec.u_bandlimited, "x": rec.x}
        cols.update({k: v for k, v in rec.extra.items() if np.ndim(v) == 1 and len(v) == n})
        write_text_atomic(stage / "truth_force.csv", format_table(cols))
        truth = {
            "card": card.name,
            "seed": int(seed),
            "command": " ".join(command) if command else None,
            "n_samples": n,
            "fps": float(1.0 / (rec.t[1] - rec.t[0])),
            "parameters": rec.params,
            "units": {"omega0": "rad/s", "gamma": "1/s", "f0": "Hz", "sigma_noise": card.signal_units,
                      "force_mean": f"{card.signal_units}/s^2", "x_rest": card.signal_units},
            "force": {"file": "truth_force.csv", "columns": ["t", "u", "u_bandlimited", "x"] + [k for k in rec.extra if k != "theta"]},
        }
        if "theta" in rec.extra:
            truth["theta"] = np.asarray(rec.extra["theta"]).tolist()
        write_json_atomic(stage / "truth.json", truth)
