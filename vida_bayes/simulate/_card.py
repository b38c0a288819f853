"""A card's truth (or a draw from its prior) through the time-domain simulator, and the files ``vida simulate`` writes."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from .._errors import VidaInputError
from .._io import staged_output_dir, write_json_atomic, write_text_atomic
from ..cards import Card, load_card
from ..fit.model import OscillatorModel
from ..fit.run import RestSpec
from ..fit.spectrum import interpolation_matrix, knot_psd_function
from ..integrator import SimulatedRecord, simulate_oscillator, truth_from_card
from ..tracks_io import format_table, write_tracks


def calibration_rest(card: Card):
    """The rest position a calibration fit is given: the card's rule, or a known ``x_rest = 0`` for a wind card.

    The wind card needs the user's rest position (``--rest``); in simulations
    it is known exactly, as a user who measured it would pass ``--rest 0``.
    """
    if card.phenomenon is not None and card.phenomenon.kind == "wind":
        return RestSpec(kind="fixed", value=0.0)
    return RestSpec.from_card(card)


def prior_model(card: Card, n: int, dt: float):
    """The card's model on a record of ``n`` samples at ``dt`` (its geometry only), phenomenon bound.

    The record itself is a placeholder (a sinusoid about 1, so a wind card's
    check that the tip is downwind of the rest passes); prior draws and the
    names of the sampled coordinates depend only on ``n``, ``dt`` and the card.
    """
    y = 1.0 + 0.1 * np.sin(np.arange(n))
    phenomenon = None
    if card.phenomenon is not None:
        phenomenon = copy.copy(card.phenomenon).bind(y, dt, calibration_rest(card), {})
    return OscillatorModel(y, dt, card, phenomenon=phenomenon)


def _model_force_psd(model, theta):
    """``G_u(f)`` the model implies at ``theta``: knots, times the phenomenon's gain; flat beyond Nyquist.

    Held at its Nyquist value above Nyquist, as the likelihood's alias terms assume.
    """
    f_nyq = 0.5 / model.dt
    knots = np.asarray(theta[3 : 3 + model.n_knots], dtype=float)

    def psd(f):
        f = np.asarray(f, dtype=float)
        out = np.zeros_like(f)
        pos = f > 0
        fe = np.minimum(f[pos], f_nyq)
        log_g = interpolation_matrix(model.knots_hz, fe) @ knots
        gain, _ = model.phenomenon.log_gain(model, theta[None, :], omega=2 * np.pi * fe)
        if gain is not None:
            log_g = log_g + gain[0]
        out[pos] = np.exp(log_g)
        return out

    return psd


def truth_from_prior(card: Card, duration: float, fps: float, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """Draw every sampled parameter from the card's prior (for calibration).

    Returns the simulator's arguments and ``theta``, the draw in the fit's
    sampled coordinates.  For a phenomenon card ``theta`` includes its sampled
    parameters (hull size, sea state, wind), and the force has the PSD the
    model implies at the draw (:func:`_model_force_psd`) and its mean force
    (zero unless the phenomenon sets one, e.g. the von Kármán wind's
    ``kappa V̄² (1 + I²)``): the fit's own generative model, run in the time
    domain.
    """
    n = int(round(duration * fps))
    model = prior_model(card, n, 1.0 / fps)
    theta = model.sample_prior(rng, 1)[0]
    p = model.unpack(theta)
    x_rest = 0.0
    if card.rest_kind != "data_mean" and card.phenomenon is None:
        x_rest = float(card.rest_prior.sample(rng))
    force_mean = 0.0
    if card.phenomenon is not None:
        force_psd = _model_force_psd(model, theta)
        if "x_rest" in model.names:
            x_rest = float(theta[model.names.index("x_rest")])
        force_mean = float(getattr(model.phenomenon, "simulation_force_mean", lambda m, t: 0.0)(model, theta))
    else:
        force_psd = knot_psd_function(model.knots_hz, p["log_psd_knots"])
    return {
        "omega0": float(p["omega0"]),
        "gamma": float(p["gamma"]),
        "sigma_noise": float(p["sigma_noise"]),
        "force_psd": force_psd,
        "force_mean": force_mean,
        "x_rest": x_rest,
        "oversample": int(card.simulate.get("oversample", 8)),
    }, theta


def simulate_card(card="generic_oscillator", duration: float = 60.0, fps: float = 30.0, seed: int = 0, from_prior: bool = False):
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
