"""The integrator: time-domain simulation of the forced oscillator (the truth for tests and calibration).

The force is a stationary Gaussian process with a given one-sided PSD
``G_u(f)`` (signal²/s⁴/Hz) plus a mean, synthesised on a fine time grid
(``oversample`` steps per frame).  The oscillator

    x'' + gamma x' + omega0² x = u(t)

is integrated by the *exact* discretisation of the linear ODE for a force
that is linear between fine steps (first-order hold, ``scipy.signal.cont2discrete``),
after a warm-up long enough for the start-up transient to die out.  The
displacement is then sampled at the frame times and white tracking noise is
added.  Nothing here uses the frequency-domain likelihood, so tests of the
likelihood against this simulator are not circular.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import fft as spfft

from ._errors import VidaInputError

__all__ = [
    "SimulatedRecord",
    "discrete_oscillator",
    "interpolation_compensated",
    "red_psd",
    "simulate_oscillator",
    "truth_from_card",
    "white_psd",
]


def red_psd(level: float, corner_hz: float, slope: float):
    """``G(f) = level / (1 + (f/corner_hz)²)^(slope/2)``: flat below the corner, ``f^-slope`` above."""

    def psd(f):
        f = np.asarray(f, dtype=float)
        return level / (1.0 + (f / corner_hz) ** 2) ** (slope / 2.0)

    return psd


def white_psd(level: float):
    """A flat one-sided PSD ``G(f) = level``."""

    def psd(f):
        return np.full_like(np.asarray(f, dtype=float), level)

    return psd


@dataclass
class SimulatedRecord:
    """A simulated tracking record with its truth.

    Attributes
    ----------
    t : ndarray
        Frame times (s), starting at 0.
    y : ndarray
        Observed signal: displacement plus white noise (signal units).
    x : ndarray
        Noise-free displacement at the frames.
    u : ndarray
        The force per unit mass at the frames (signal/s²), mean included.
    u_bandlimited : ndarray
        The same force low-passed to the frame Nyquist frequency: what any
        estimate from frames can recover.
    params : dict
        ``omega0``, ``gamma``, ``zeta``, ``f0``, ``sigma_noise``,
        ``force_mean``, ``x_rest``.
    """

    t: np.ndarray
    y: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_bandlimited: np.ndarray
    params: dict
    extra: dict = field(default_factory=dict)


def interpolation_compensated(u_fine):
    """The fine-grid force pre-emphasised for the linear interpolation the ODE applies between its steps.

    The exact first-order-hold discretisation (:func:`discrete_oscillator`)
    integrates the force interpolated linearly between grid steps ``h``, whose
    power spectrum is the grid's times ``sinc⁴(f h)``: with 8 steps per frame
    2.1 % short at the frame Nyquist frequency and 0.6 % at half of it, where
    the likelihood models a force of the stated PSD in continuous time.
    ``u - Δ²u / 12`` has the gain
    ``1 + (π f h)² / 3 + O((f h)⁴)``, the inverse of ``sinc²`` to that order:
    the interpolated force then has the grid's spectrum to 0.04 % at the frame
    Nyquist frequency (8 steps per frame).  The ends repeat their neighbours.

    Parameters
    ----------
    u_fine : ndarray, shape (m,)
        Force on the fine grid (signal/s²).
    """
    u = np.asarray(u_fine, dtype=float)
    if u.size < 3:
        return u.copy()
    padded = np.concatenate([u[:1], u, u[-1:]])
    return u - (padded[2:] - 2.0 * u + padded[:-2]) / 12.0


def discrete_oscillator(omega0: float, gamma: float, h: float):
    """Numerator and denominator of the exact first-order-hold discretisation (force -> displacement).

    Parameters
    ----------
    omega0 : float
        Natural angular frequency (rad/s).
    gamma : float
        Damping coefficient (1/s).
    h : float
        Step of the grid the force is given on (s); the force is linear between steps.

    Returns
    -------
    num, den : ndarray
        Transfer-function coefficients for ``scipy.signal.lfilter``.
    """
    A = np.array([[0.0, 1.0], [-omega0**2, -gamma]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    D = np.array([[0.0]])
    from scipy import signal as sps  # here, not at import: scipy.signal takes ~0.9 s to import

    Ad, Bd, Cd, Dd, _ = sps.cont2discrete((A, B, C, D), h, method="foh")
    num, den = sps.ss2tf(Ad, Bd, Cd, Dd)
    return np.real(num[0]), np.real(den)


def simulate_oscillator(
    omega0: float,
    gamma: float,
    force_psd,
    duration: float,
    fps: float,
    sigma_noise: float,
    force_mean: float = 0.0,
    x_rest: float = 0.0,
    oversample: int = 8,
    rng: np.random.Generator | int | None = None,
    max_warmup_s: float = 4000.0,
    force_generator=None,
) -> SimulatedRecord:
    """Simulate ``y(t) = x(t) + e(t)`` for a randomly forced oscillator.

    Parameters
    ----------
    omega0 : float
        Natural angular frequency (rad/s).
    gamma : float
        Damping coefficient (1/s).
    force_psd : callable
        One-sided PSD of the force fluctuation, ``G_u(f)`` with ``f`` in Hz,
        in (signal/s²)²/Hz.
    duration : float
        Record length (s); ``N = round(duration * fps)`` frames.
    fps : float
        Frame rate (1/s).
    sigma_noise : float
        Standard deviation of the white tracking noise (signal units).
    force_mean : float
        Mean force per unit mass ``ū`` (signal/s²); shifts the mean position
        by ``ū / omega0²``.
    x_rest : float
        Rest position (signal units).
    oversample : int
        Fine integration steps per frame.
    rng : Generator or int or None
        Random source (a seed is turned into ``numpy.random.default_rng(seed)``).
    force_generator : callable, optional
        ``(m, h, rng) -> (u_fine, series)``: the force on the fine grid (length
        ``m``, step ``h``, mean included) and a dict of other fine-grid series
        (e.g. the wind speed) to sample at the frames into ``extra``.  Replaces
        ``force_psd`` and ``force_mean``.
    """
    if not (omega0 > 0 and gamma > 0 and duration > 0 and fps > 0 and sigma_noise >= 0):
        raise VidaInputError("simulate: omega0, gamma, duration, fps must be > 0 and sigma_noise >= 0")
    rng = np.random.default_rng(rng)
    n = int(round(duration * fps))
    h = 1.0 / (fps * oversample)
    n_warm_frames = int(np.ceil(min(max(12.0 / gamma, 20.0 / omega0 * 2 * np.pi), max_warmup_s) * fps))
    m = (n + n_warm_frames) * oversample
    m_fft = spfft.next_fast_len(m, real=True)
    # spectral synthesis of the force on the fine grid: one-sided PSD G -> |coef|^2 = G/(2h)
    f = np.fft.rfftfreq(m_fft, d=h)
    series = {}
    if force_generator is None:
        w = rng.standard_normal(m_fft)
        W = np.fft.rfft(w)
        gain = np.sqrt(np.maximum(force_psd(np.maximum(f, 1e-300)), 0.0) / (2.0 * h))
        gain[0] = 0.0
        U = W * gain
        u_fine = np.fft.irfft(U, n=m_fft)[:m]
    else:
        u_fine, series = force_generator(m_fft, h, rng)
        force_mean = float(np.mean(u_fine))
        U = np.fft.rfft(u_fine - force_mean)
        u_fine = u_fine[:m] - force_mean
    U_bl = U.copy()
    U_bl[f > 0.5 * fps] = 0.0
    u_bl_fine = np.fft.irfft(U_bl, n=m_fft)[:m]
    u_fine = interpolation_compensated(u_fine)

    num, den = discrete_oscillator(omega0, gamma, h)
    from scipy import signal as sps  # heavy, see discrete_oscillator

    x_fine = sps.lfilter(num, den, u_fine)
    start = n_warm_frames * oversample
    x = x_fine[start::oversample][:n] + x_rest + force_mean / omega0**2
    u = u_fine[start::oversample][:n] + force_mean
    u_bl = u_bl_fine[start::oversample][:n] + force_mean
    y = x + sigma_noise * rng.standard_normal(n)
    t = np.arange(n) / fps
    params = {
        "omega0": float(omega0),
        "gamma": float(gamma),
        "zeta": float(gamma / (2 * omega0)),
        "f0": float(omega0 / (2 * np.pi)),
        "sigma_noise": float(sigma_noise),
        "force_mean": float(force_mean),
        "x_rest": float(x_rest),
    }
    extra = {k: np.asarray(v)[start::oversample][:n] for k, v in series.items()}
    return SimulatedRecord(t=t, y=y, x=x, u=u, u_bandlimited=u_bl, params=params, extra=extra)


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


def truth_from_card(card) -> dict:
    """A card's ``[simulate]`` table as :func:`simulate_oscillator`'s keyword arguments.

    Parameters
    ----------
    card : vida_bayes.cards.Card
        Only its ``name`` and ``simulate`` table are read.

    Returns
    -------
    dict
        ``omega0`` (rad/s), ``gamma`` (1/s), ``sigma_noise`` (signal units),
        ``force_psd`` (callable, (signal/s²)²/Hz), ``force_mean`` (signal/s²),
        ``x_rest`` (signal units), ``oversample``.
    """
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
