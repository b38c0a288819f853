"""Array-first physics of the synthetic scenes (pure numpy/scipy; no files, no video).

Conventions (DESIGN.md): time in s, angular frequency in rad/s, damping
coefficient ``gamma`` in 1/s, oscillators per unit mass (or inertia)
``x'' + gamma x' + omega0² x = u(t)``.  Posterior draws of a phenomenon are
*circular* series (they come from an inverse DFT), so every response here is
the periodic steady state: the record is run through the oscillator until the
start-up transient has decayed, and signals are interpolated periodically.
"""
from __future__ import annotations

import numpy as np

from ..oscillator import C_SHAPE, beam_shape
from ..phenomena.waves import pressure_attenuation, wavenumber
from ..integrator import discrete_oscillator

__all__ = [
    "C_SHAPE",
    "beam_shape",
    "drag_factor",
    "periodic_interp",
    "sdof_periodic",
    "fine_grid",
    "deep_water_k",
    "propagate",
    "froude_krylov",
    "relax_particles",
]

G = 9.81


def drag_factor(drag_coefficient, air_density, wood_density, diameter):
    """``kappa' = c_shape C_D sigma_air 2 / (pi rho_wood D)``, m/s² per (m/s)² (DESIGN.md "Phenomena").

    The generalised force per unit mass on a cantilever branch of diameter
    ``D`` (m) in a wind ``V`` (m/s) is ``u' = kappa' V²`` (tip displacement in m).
    """
    return C_SHAPE * drag_coefficient * air_density * 2.0 / (np.pi * wood_density * diameter)


def periodic_interp(y, dt, tq):
    """Linear interpolation of circular series ``y`` (..., N) sampled every ``dt`` at times ``tq``.

    ``tq`` (s, 0 = first sample) broadcasts against ``y.shape[:-1]`` plus any
    trailing axes: ``y`` (D, N) with ``tq`` (M,) gives (D, M); with ``tq``
    (D, P) it gives (D, P) (one query set per series).
    """
    y = np.asarray(y, dtype=float)
    n = y.shape[-1]
    s = np.asarray(tq, dtype=float) / dt
    i0 = np.floor(s)
    frac = s - i0
    i0 = np.mod(i0.astype(np.int64), n)
    i1 = np.mod(i0 + 1, n)
    if y.ndim == 1:
        return y[i0] * (1 - frac) + y[i1] * frac
    if np.ndim(tq) == 1:
        return y[..., i0] * (1 - frac) + y[..., i1] * frac
    return np.take_along_axis(y, i0, axis=-1) * (1 - frac) + np.take_along_axis(y, i1, axis=-1) * frac


def fine_grid(n: int, dt: float, oversample: int):
    """Times (s, from 0) of ``n * oversample`` steps of ``dt / oversample``: one period of a circular record."""
    h = dt / oversample
    return np.arange(n * oversample) * h, h


def sdof_periodic(u, omega0: float, gamma: float, h: float, max_cycles: int = 60):
    """Periodic steady-state response of ``x'' + gamma x' + omega0² x = u(t)``.

    ``u`` (..., M) is one period of a circular force sampled every ``h``
    seconds; it is taken as linear between samples, for which the first-order
    hold discretisation (``scipy.signal.cont2discrete``, method ``"foh"``) is
    exact.  The period is repeated until ``exp(-gamma t / 2)`` is below 1e-6
    (at most ``max_cycles`` times), carrying the filter state across, and the
    last period is returned, shape of ``u``.
    """
    from scipy import signal as sps  # here, not at import: scipy.signal takes ~0.9 s to import

    u = np.asarray(u, dtype=float)
    m = u.shape[-1]
    num, den = discrete_oscillator(float(omega0), float(gamma), float(h))
    cycles = int(np.clip(np.ceil(2 * np.log(1e6) / (gamma * m * h)), 1, max_cycles))
    zi = np.zeros(u.shape[:-1] + (max(len(den), len(num)) - 1,))
    for _ in range(cycles + 1):
        x, zi = sps.lfilter(num, den, u, axis=-1, zi=zi)
    return x


def deep_water_k(omega, g: float = G):
    """Deep-water wavenumber ``k = omega² / g`` (rad/m); phase speed ``c = g / omega``."""
    return np.asarray(omega, dtype=float) ** 2 / g


def propagate(eta, dt: float, distance, g: float = G, depth=None):
    """Elevation at ``distance`` (m) down-wave from where ``eta`` (..., N) was observed.

    Each Fourier component is delayed by ``distance / c(omega)``, i.e.
    multiplied by ``exp(-j k distance)`` with ``k`` the linear wavenumber
    (deep water ``k = omega²/g``, phase speed ``g/omega``; in water of
    ``depth`` m, ``omega² = g k tanh(k depth)``).  Returns the rfft
    coefficients (..., N//2+1) and omega.
    """
    n = np.shape(eta)[-1]
    E = np.fft.rfft(eta, axis=-1)
    omega = 2 * np.pi * np.fft.rfftfreq(n, d=dt)
    k = wavenumber(omega, depth, g)
    return E * np.exp(-1j * k * distance), omega


def _s(q, length):
    """``∫_{-l/2}^{l/2} exp(-j q x) dx = 2 sin(q l/2) / q`` (-> l at q = 0)."""
    q = np.asarray(q, dtype=float)
    half = q * length / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(np.abs(half) < 1e-6, length, 2 * np.sin(half) / np.where(q == 0, 1, q))
    return out


def _p(q, length):
    """``∫ x exp(-j q x) dx = -j (2/q²)[sin(q l/2) - (q l/2) cos(q l/2)]`` over the length (-> 0 at q = 0)."""
    q = np.asarray(q, dtype=float)
    half = q * length / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        big = (2 / np.where(q == 0, 1, q) ** 2) * (np.sin(half) - half * np.cos(half))
    small = q * length**3 / 12  # series: the bracket ~ half³/3
    return -1j * np.where(np.abs(half) < 1e-3, small, big)


def froude_krylov(omega, length, beam, draft, heading_rel, rho: float = 1025.0, g: float = G, depth=None):
    """Froude–Krylov excitation per unit wave amplitude on a rectangular block hull.

    The dynamic pressure ``rho g a exp(-k d)`` (deep water; in water of ``depth``
    m, ``rho g a cosh(k (depth - d)) / cosh(k depth)`` with the finite-depth
    wavenumber) of a wave travelling at
    ``heading_rel`` (rad, 0 = along the hull's length, towards its bow at
    +x) is integrated over the bottom ``[-L/2, L/2] x [-B/2, B/2]``:

    * heave force ``F/a = rho g e^{-kd} S(k cos b, L) S(k sin b, B)``;
    * pitch moment (bow up positive) ``M_p/a = rho g e^{-kd} P(k cos b, L) S(k sin b, B)``,
      whose magnitude for head seas is ``rho g B (2/k²)[sin(kL/2) - (kL/2)cos(kL/2)] e^{-kd}``;
    * roll moment (+y side up positive) ``M_r/a = rho g e^{-kd} S(k cos b, L) P(k sin b, B)``.

    Returns ``(F, M_pitch, M_roll)`` (complex, shape of ``omega``) in N/m and N·m/m.
    """
    k = wavenumber(omega, depth, g)
    kx, ky = k * np.cos(heading_rel), k * np.sin(heading_rel)
    bottom = rho * g * pressure_attenuation(k, draft, depth)
    return (
        bottom * _s(kx, length) * _s(ky, beam),
        bottom * _p(kx, length) * _s(ky, beam),
        bottom * _s(kx, length) * _p(ky, beam),
    )


def relax_particles(wind, dt, x0, y0, tau, settling, ref_x, sign, mean_speed, box, frame_dt, n_frames, oversample=4):
    """Particles whose horizontal velocity relaxes to the local wind: ``dv/dt = (V(t - Delta) - v)/tau``.

    ``wind`` (D, N): circular wind-speed draws at the observed tree (m/s,
    every ``dt``; time 0 = first sample).  The wind reaches a particle at
    horizontal position ``x`` with the frozen-turbulence delay
    ``Delta = sign (x - ref_x) / mean_speed`` (its downwind distance over the
    draw's mean speed, ``mean_speed`` (D,)), so the field is consistent in
    space.  Vertical motion is the settling speed ``settling`` (P,), m/s
    downwards (the terminal velocity under the same drag).  Each of the
    ``oversample`` steps per frame holds the local wind constant over the
    step and integrates the relaxation exactly (exponential step, not Euler).
    Positions wrap around ``box = (x_lo, x_hi, y_lo, y_hi)`` (m, y up).

    Returns ``x, y, v`` each (D, n_frames, P), float32, at the frame times
    ``k * frame_dt``: positions (m) and horizontal velocity (m/s, signed;
    ``sign`` > 0 blows towards +x).
    """
    d = wind.shape[0]
    p = np.shape(x0)[0]
    x = np.broadcast_to(x0, (d, p)).astype(float)
    y = np.broadcast_to(y0, (d, p)).astype(float)
    mean_speed = np.asarray(mean_speed, dtype=float)[:, None]
    x_lo, x_hi, y_lo, y_hi = box
    h = frame_dt / oversample

    def local(t):
        delay = sign * (x - ref_x) / mean_speed
        return sign * periodic_interp(wind, dt, t - delay)

    v = local(0.0)
    a = np.exp(-h / tau)
    b = tau * (1 - a)
    xs, ys, vs = [np.empty((d, n_frames, p), dtype=np.float32) for _ in range(3)]
    for k in range(n_frames):
        xs[:, k], ys[:, k], vs[:, k] = x, y, v
        for j in range(oversample):
            w = local((k * oversample + j) * h)
            x = x + w * h + (v - w) * b
            v = w + (v - w) * a
            y = y - settling * h
            x = x_lo + np.mod(x - x_lo, x_hi - x_lo)
            y = y_lo + np.mod(y - y_lo, y_hi - y_lo)
    return xs, ys, vs
