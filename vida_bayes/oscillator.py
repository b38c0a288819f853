"""Physics of the driven, damped harmonic oscillator (paper §3.1, §4.1).

Conventions (per unit mass, paper Eq. 1)::

    x'' + gamma x' + omega0**2 x = u(t),      u = f / m

* ``omega0`` natural angular frequency (rad/s); ``f0 = omega0 / 2 pi`` (Hz).
* ``gamma`` damping coefficient (1/s); damping ratio ``zeta = gamma / (2 omega0)``.
* ``H(omega) = 1 / (omega0**2 - omega**2 + j gamma omega)``, so that a force
  ``u = U e^{j omega t}`` produces ``x = H(omega) U e^{j omega t}``.
* ``rho**2(omega) = |H|**2 / m**2`` (paper Eq. 4); with ``m = 1`` it is |H|².
* Phase delay ``theta = arg H``: ``tan theta = -gamma omega / (omega0**2 - omega**2)``
  (the paper's formula with the parenthesis it lost), in ``(-pi, 0]``.

All functions are pure numpy and broadcast over their arguments.
"""
from __future__ import annotations

import numpy as np

#: The generalized-SDOF constant of the cantilever beam, ∫φ / ∫φ² = 81/52 (paper Eq. 6).
C_SHAPE = 81.0 / 52.0


def transfer_function(omega, omega0, gamma):
    """Complex transfer function ``H(omega) = 1/(omega0² - omega² + j gamma omega)``.

    Parameters
    ----------
    omega : array_like
        Angular frequency (rad/s).
    omega0 : array_like
        Natural angular frequency (rad/s).
    gamma : array_like
        Damping coefficient (1/s).

    Returns
    -------
    ndarray of complex
        Displacement per unit force-per-mass (s²).
    """
    omega = np.asarray(omega, dtype=float)
    return 1.0 / (np.asarray(omega0) ** 2 - omega**2 + 1j * np.asarray(gamma) * omega)


def transfer_power(omega, omega0, gamma):
    """``|H(omega)|² = 1 / ((omega0² - omega²)² + gamma² omega²)`` (s⁴), real and fast."""
    omega = np.asarray(omega, dtype=float)
    w2 = omega * omega
    return 1.0 / ((np.asarray(omega0) ** 2 - w2) ** 2 + np.asarray(gamma) ** 2 * w2)


def rho2(omega, omega0, gamma, mass=1.0):
    """Magnification factor squared, paper Eq. 4: ``|H|² / m²``.

    ``x_i = rho(omega_i) f_i`` (paper Eq. 5) relates the amplitude of a force
    component ``f_i`` (newtons, with ``mass`` in kg) to the displacement
    amplitude ``x_i``.  With the default ``mass=1`` the force is per unit mass.
    """
    return transfer_power(omega, omega0, gamma) / np.asarray(mass, dtype=float) ** 2


def phase(omega, omega0, gamma):
    """Phase delay ``theta(omega)`` of the displacement behind the force (rad).

    ``tan theta = -gamma omega / (omega0² - omega²)``; ``theta`` runs from 0
    (well below resonance) through ``-pi/2`` (at ``omega0``) to ``-pi``.
    """
    omega = np.asarray(omega, dtype=float)
    return np.arctan2(-np.asarray(gamma) * omega, np.asarray(omega0) ** 2 - omega**2)


def half_power_width(omega0, gamma):
    """Exact width (rad/s) of the band where ``|H|²`` is at least half its maximum.

    The paper (§3.2) uses the fact that this width equals ``gamma`` for small
    ``gamma``; this function gives the exact value for checking that claim:
    the half-power points solve ``(omega0² - w²)² + gamma² w² = 2 min(...)``.
    """
    omega0 = np.asarray(omega0, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    # |H|^-2 as a quadratic in s = w^2:  s^2 + (gamma^2 - 2 omega0^2) s + omega0^4
    b = gamma**2 - 2 * omega0**2
    s_peak = np.maximum(-b / 2, 0.0)
    d_min = s_peak**2 + b * s_peak + omega0**4
    # solve s^2 + b s + omega0^4 - 2 d_min = 0
    c = omega0**4 - 2 * d_min
    disc = np.sqrt(b * b - 4 * c)
    s_hi = (-b + disc) / 2
    s_lo = np.maximum((-b - disc) / 2, 0.0)
    return np.sqrt(s_hi) - np.sqrt(s_lo)


def beam_shape(h, length=1.0):
    """Cantilever shape function ``phi(h) = (h/l)²(6 - 4h/l + (h/l)²)/3`` (paper §4.1).

    Normalised so that ``phi(l) = 1`` for every length (the paper's printed
    form holds for ``l = 1``).  ``h`` and ``length`` in the same unit.
    """
    r = np.asarray(h, dtype=float) / float(length)
    return r**2 * (6.0 - 4.0 * r + r**2) / 3.0


def c_shape() -> float:
    """The cantilever constant ``∫φ dh / ∫φ² dh = 81/52`` (paper Eq. 6)."""
    return C_SHAPE


def damping_ratio(omega0, gamma):
    """``zeta = gamma / (2 omega0)`` (dimensionless)."""
    return np.asarray(gamma) / (2.0 * np.asarray(omega0))


def natural_frequency_hz(omega0):
    """``f0 = omega0 / (2 pi)`` (Hz)."""
    return np.asarray(omega0) / (2.0 * np.pi)
