"""Posterior draws of the force time series (and of other latent series, e.g. wave elevation).

The force is not sampled by emcee: given one posterior draw of the
parameters the observed signal and the band-limited force are jointly
Gaussian, so the force's conditional given the data is Gaussian too and can be
drawn exactly.  Two ways of computing it live here.

**Exact finite-record conditional** (:func:`latent_draws`, the default).  The
observation is ``y(tau) = x(tau) + e(tau)``, ``tau = 0 .. N-1`` at period
``T`` (s), with the record's mean removed and treated as a zero-mean
stationary series; ``x`` is the *sampled* oscillator displacement and ``e``
white tracking noise.  A latent series ``z`` (the force ``u`` per unit mass, or
the wave elevation ``eta``), band-limited to Nyquist, has one-sided PSD
``G_z(f)`` and reaches the displacement through a transfer ``A(omega)``
(``H`` for the force, ``H T_hull`` for waves).  With the same spectrum of the
sampled displacement as the likelihood (``vida_bayes.fit.likelihood``)::

    S_y(f)  = |A|² G_z + G_alias + G_n,     G_alias = (|H(ω-ω_s)|² + |H(ω+ω_s)|²) G_u(Nyquist)
    S_zy(f) = G_z conj(A)                   (cross-spectrum: E[z(t+τ) y(t)])

the auto- and cross-covariances ``c_yy(τ)``, ``c_zy(τ)`` are their inverse
Fourier transforms (one-sided PSD -> ``c(τ) = ∫_0^{1/2T} G(f) cos(2π f τ T) df``;
the white noise gives ``σ_n²`` at lag 0 only).  They are computed by inverse
FFT of the spectra evaluated on a fine frequency grid of period ``L T`` with
``L >= 8 N`` and long enough that the oscillator's covariance, which decays as
``exp(-γ t / 2)``, has fallen by ``exp(-PERIOD_EFOLDS)`` over ``L - N``
samples: the circulant covariance on ``L`` then equals the true Toeplitz one on
the record's ``N`` samples up to that periodisation error (doubling ``L``
and the e-folds leaves the conditional mean unchanged to a few parts per
million; ``tests/test_force.py`` compares it with a dense conditional).
Then::

    E[z | y]  = C_zy C_yy⁻¹ y                        (conjugate gradients, solve_covariance)
    z | y     = z_s + C_zy C_yy⁻¹ (y - y_s)          (Matheron's rule)

with ``(z_s, y_s)`` a joint prior draw made by circulant embedding on the
period ``L`` (consistent with the covariances above, so the draw is exact).
Nothing is periodic in the record itself: the ends are as good as the data
allow.  Cost: one preconditioned conjugate-gradient Toeplitz solve per draw
(:func:`solve_covariance`; Levinson recursion, O(N²), where it does not
converge) plus a few FFTs of length ``L``, vectorised over draws.  The fine
grid's FFTs dominate on long records (about a second per draw at N ~ 10^5), so
above :data:`EXACT_MAX_N` samples ``method="auto"`` falls back to the circular
method below (ask for ``method="exact"`` to insist).

**Circular Wiener filter** (:func:`wiener_draws`, the fallback).  The DFT
coefficients of the force, paper convention, bins ``nu = 1 .. floor(N/2)-1``,
treated as independent (the record as periodic)::

    E[U | Y]   = G_u H* Y / (|H|² G_u + G_e)
    Var[U | Y] = G_u G_e / (|H|² G_u + G_e) / (2 N T)

with ``G_e = G_n + G_alias``, ``G_n = 2 T σ_n²``.  O(N log N), exact in the
interior, but the wrap-around corrupts the posterior mean for a few
resonance decay times (about 2 s on a 60 s record with γ = 0.5 1/s) at each
end.

Both return draws with their record mean removed (the DC bin of the circular
method is zero): the record's mean force ``ū`` is the caller's
(``force_mean``), from the mean position and the rest position.
"""
from __future__ import annotations

import threading

import numpy as np
import scipy.fft as spfft
from scipy.linalg import solve_toeplitz

from ..oscillator import transfer_function
from .spectrum import interpolation_matrix

#: Above this many samples ``method="auto"`` uses the circular Wiener filter: the exact draws cost
#: 30-36 ms each at N = 18000 (7 s for a fit folder's 200) and 0.8 s each at N = 180000.
EXACT_MAX_N = 20000
#: The fine grid's period is at least this many record lengths.
MIN_PERIOD_FACTOR = 8
#: e-folds of the oscillator covariance's decay required over ``L - N`` lags (exp(-14) ≈ 1e-6).
PERIOD_EFOLDS = 14.0
#: Largest fine-grid period (samples); a resonance narrower than this resolves is clipped to it.
MAX_PERIOD = 1 << 23
#: Relative residual of the Toeplitz solve above which it is refined once.
RESIDUAL_TOL = 1e-8
#: Relative residual at which the conjugate-gradient solve (:func:`solve_covariance`) stops.
PCG_TOL = 1e-10
#: Conjugate-gradient iterations after which a draw's system is solved by Levinson recursion instead.
PCG_MAX_ITER = 300
#: The stall rule: a row whose CG residual is not below ``PCG_STALL_DROP`` of its start after
#: ``PCG_STALL_ITER`` iterations goes to Levinson at once.  On a boat's spectra (hull zeros, the
#: JONSWAP cut-off) CG rarely converges within ``2 PCG_MAX_ITER`` iterations and those were wasted
#: (benchmarks/investigations/pcg_stall.py); a row that will converge has dropped far below this by then.
PCG_STALL_ITER = 100
PCG_STALL_DROP = 1e-2
#: Float64 elements per work array (bounds the draws handled together).
_CHUNK_ELEMENTS = 1 << 21
#: Refinement steps of a solve by a Toeplitz matrix's inverse in Gohberg–Semencul form before Levinson
#: recursion is used instead (:class:`ToeplitzInverse`).
INVERSE_REFINE_STEPS = 6
#: Normwise backward error at which a refined solve by the inverse is accepted (a stable solver's, ~N eps).
INVERSE_BACKWARD_TOL = 1e-13
#: Bytes of :class:`ToeplitzInverse` factors kept between calls: the force's and the phenomenon's draws of
#: one fit folder solve with the same covariances, 200 draws each at least (a kept factor is 16 N bytes:
#: 0.3 MB at N = 18,000).
_INVERSE_CACHE_BYTES = 128 << 20


# -- spectra -------------------------------------------------------------------------
def _h2(w2, omega0_2, gamma_2):
    """``|H|²`` from ``omega²``, ``omega0²``, ``gamma²`` (as the likelihood computes it)."""
    d = omega0_2 - w2
    return 1.0 / (d * d + gamma_2 * w2)


def _spectra(model, theta, omega=None):
    """``(G_u, H, G_alias, G_n)``: force PSD, transfer, aliased displacement PSD, noise PSD.

    ``G_u`` includes the phenomenon's gain; the first three are (S, M) at the
    analysis bins, or (S, F) at ``omega`` (rad/s, all > 0); ``G_n`` is (S, 1).
    """
    theta = np.atleast_2d(theta)
    p = model.unpack(theta)
    dt = model.dt
    log_nyq = p["log_psd_knots"][:, -1]
    if omega is None:
        omega = model.omega
        log_g = p["log_psd_knots"] @ model.B.T
        gain, gain_nyq = model.log_gain(theta)
    else:
        omega = np.asarray(omega, dtype=float)
        log_g = p["log_psd_knots"] @ interpolation_matrix(model.knots_hz, omega / (2 * np.pi)).T
        gain, gain_nyq = model.log_gain(theta, omega=omega)
    if gain is not None:
        log_g, log_nyq = log_g + gain, log_nyq + gain_nyq
    g_u = np.exp(log_g)
    H = transfer_function(omega[None, :], p["omega0"][:, None], p["gamma"][:, None])
    ws = 2 * np.pi / dt
    o2, g2 = (p["omega0"] ** 2)[:, None], (p["gamma"] ** 2)[:, None]
    alias = (_h2((omega - ws) ** 2, o2, g2) + _h2((omega + ws) ** 2, o2, g2)) * np.exp(log_nyq)[:, None]
    g_n = 2 * dt * p["sigma_noise"][:, None] ** 2
    return g_u, H, alias, g_n


def wiener_terms(model, theta, omega=None):
    """Per-draw ``(G_u, H, G_e)``: force PSD, oscillator transfer and the PSD the force cannot explain.

    Parameters
    ----------
    model : OscillatorModel
    theta : ndarray, shape (S, D)
        Draws of the sampled parameters.
    omega : ndarray, shape (F,), optional
        Angular frequencies (rad/s, > 0) to evaluate at; default the analysis bins.

    Returns
    -------
    g_u : ndarray, shape (S, M) or (S, F)
        One-sided force PSD ((signal/s²)²/Hz), the phenomenon's gain included.
    H : ndarray of complex, same shape
        ``1/(omega0² - omega² + j gamma omega)`` (s²).
    g_e : ndarray, same shape
        ``G_n + G_alias`` (signal²/Hz): white noise ``2 T sigma_noise²`` plus the
        first aliases of the sampled displacement (force held at its Nyquist level).
    """
    g_u, H, alias, g_n = _spectra(model, theta, omega)
    return g_u, H, g_n + alias


def force_latent(model):
    """The default latent of :func:`latent_draws`: the force itself, ``(theta, omega) -> (G_u, H)``."""

    def latent(theta, omega):
        g_u, H, _, _ = _spectra(model, theta, omega)
        return g_u, H

    return latent


# -- draws ---------------------------------------------------------------------------
def force_draws(model, theta, force_mean=None, rng=None, mean_only: bool = False, method: str = "auto") -> np.ndarray:
    """Draws of the force per unit mass ``u(t)`` at the sample times (signal/s²).

    Parameters
    ----------
    model : OscillatorModel
    theta : ndarray, shape (S, D)
        Posterior draws of the sampled parameters.
    force_mean : ndarray, shape (S,), optional
        Mean force ``ū`` per draw (signal/s²), added to the zero-mean draws; zero if omitted.
    rng : Generator or int, optional
    mean_only : bool
        Return the conditional means instead of draws.
    method : {"auto", "exact", "circular"}
        See :func:`latent_draws`.

    Returns
    -------
    ndarray, shape (S, N)
    """
    theta = np.atleast_2d(theta)
    u = latent_draws(model, theta, None, rng=rng, mean_only=mean_only, method=method)
    if force_mean is not None:
        u = u + np.asarray(force_mean, dtype=float)[:, None]
    return u


def latent_draws(model, theta, latent=None, rng=None, mean_only: bool = False, method: str = "auto") -> np.ndarray:
    """Posterior draws of a latent series ``z(t)`` seen through the oscillator, one per parameter draw.

    Parameters
    ----------
    model : OscillatorModel
        Holds the data ``model.y`` (its mean is removed here), ``dt`` and the spectra.
    theta : ndarray, shape (S, D)
        Posterior draws of the sampled parameters.
    latent : callable, optional
        ``latent(theta, omega) -> (G_z, A)``, each (S', F) for ``theta`` (S', D)
        (a subset of the draws: they are processed in chunks) at angular
        frequencies ``omega`` (F,) (rad/s, all > 0, at most Nyquist): the one-sided PSD of the
        latent (units²/Hz) and its complex transfer to the displacement
        (signal per unit of ``z``), so that ``|A|² G_z`` is the displacement PSD
        due to the force.  Default: the force, ``(G_u, H)``.  The aliases and
        the noise come from ``model`` and ``theta``.
    rng : Generator or int, optional
    mean_only : bool
        Return the conditional means ``E[z | y]`` instead of draws.
    method : {"auto", "exact", "circular"}
        ``"exact"``: the finite-record Gaussian conditional (module docstring);
        ``"circular"``: the per-bin Wiener filter (:func:`wiener_draws`), which
        treats the record as periodic; ``"auto"``: exact up to
        :data:`EXACT_MAX_N` samples, circular above (the exact one costs O(N²) per draw).

    Returns
    -------
    ndarray, shape (S, N)
        Draws with their record mean removed.
    """
    theta = np.atleast_2d(theta)
    if latent is None:
        latent = force_latent(model)
    if method not in ("auto", "exact", "circular"):
        raise ValueError(f"method must be 'auto', 'exact' or 'circular', got {method!r}")
    rng = np.random.default_rng(rng)
    if method == "circular" or (method == "auto" and model.n > EXACT_MAX_N):
        g_z, A = latent(theta, model.omega)
        _, _, alias, g_n = _spectra(model, theta)
        return wiener_draws(model, g_z, A, g_n + alias, rng=rng, mean_only=mean_only)
    return _exact_draws(model, theta, latent, rng, mean_only)


def fine_period(n: int, dt: float, omega0, gamma) -> np.ndarray:
    """Fine-grid period ``L`` (samples, FFT-friendly) per draw: ``>= 8 N`` and past the covariance's decay.

    The oscillator's impulse response decays at rate ``gamma/2`` (underdamped)
    or ``gamma/2 - sqrt(gamma²/4 - omega0²)`` (overdamped, the slow pole), 1/s;
    ``L - N`` lags must span :data:`PERIOD_EFOLDS` e-folds of it.
    """
    omega0, gamma = np.atleast_1d(omega0).astype(float), np.atleast_1d(gamma).astype(float)
    half = gamma / 2
    # overdamped: the slow pole's rate half - sqrt(half² - omega0²), written without cancellation
    slow = omega0**2 / (half + np.sqrt(np.maximum(half**2 - omega0**2, 0.0)))
    rate = np.where(half < omega0, half, slow)
    need = n + np.ceil(PERIOD_EFOLDS / (rate * dt))
    need = np.clip(np.maximum(need, MIN_PERIOD_FACTOR * n), 2 * n, MAX_PERIOD).astype(int)
    return np.array([spfft.next_fast_len(int(m), real=True) for m in need])


def _fine_omega(L: int, dt: float) -> np.ndarray:
    omega = 2 * np.pi * np.arange(L // 2 + 1) / (L * dt)
    omega[0] = omega[1] / 2  # the DC sample of the spectra (kept finite; the record mean is removed anyway)
    return omega


def _exact_draws(model, theta, latent, rng, mean_only):
    n, dt = model.n, model.dt
    y = model.y - model.y.mean()
    p = model.unpack(theta)
    Ls = fine_period(n, dt, p["omega0"], p["gamma"])
    out = np.empty((theta.shape[0], n))
    order = np.argsort(Ls, kind="stable")
    start = 0
    sorted_L = Ls[order]
    while start < len(order):
        # draws with similar L together; the largest L of a chunk sets its grid, so a chunk of k
        # draws (L ascending) costs k * L[start + k - 1] elements: the most that fit the budget
        k = np.arange(1, len(order) - start + 1)
        size = max(1, int(np.count_nonzero(k * sorted_L[start:] <= _CHUNK_ELEMENTS)))
        idx = order[start : start + size]
        L = int(Ls[idx].max())
        out[idx] = _exact_chunk(model, theta[idx], latent, y, L, rng, mean_only)
        start += len(idx)
    return out


def _exact_chunk(model, theta, latent, y, L, rng, mean_only):
    """Exact conditional draws for a chunk of parameter draws sharing the fine period ``L``."""
    n, dt = model.n, model.dt
    s = theta.shape[0]
    omega = _fine_omega(L, dt)
    g_z, A = latent(theta, omega)
    _, _, alias, g_n = _spectra(model, theta, omega)
    # a real series has real DC and Nyquist coefficients: make A real there so that the prior draw
    # below and the covariances agree exactly
    A = np.array(A, dtype=complex)
    A[:, 0] = A[:, 0].real
    if L % 2 == 0:
        A[:, -1] = A[:, -1].real
    sigma2 = g_n[:, 0] / (2 * dt)
    # eigenvalues of the L-periodic covariances: one-sided G -> two-sided G/2 -> c = irfft(G/2)/T
    lam_z = g_z / (2 * dt)
    lam_a = alias / (2 * dt)
    lam_y = (A.real**2 + A.imag**2) * lam_z + lam_a
    c_yy = spfft.irfft(lam_y, n=L, axis=1)[:, :n]
    c_yy[:, 0] += sigma2
    cross = lam_z * np.conj(A)  # the spectrum of c_zy(τ) = E[z(t+τ) y(t)]
    if mean_only:
        r = np.broadcast_to(y, (s, n))
        z = np.zeros((s, n))
    else:
        # a joint prior draw (z_s, y_s) by circulant embedding on the period L
        W = spfft.rfft(rng.standard_normal((s, L)), axis=1) * np.sqrt(lam_z)
        z = spfft.irfft(W, n=L, axis=1)[:, :n]
        Ys = W * A + spfft.rfft(rng.standard_normal((s, L)), axis=1) * np.sqrt(lam_a)
        y_s = spfft.irfft(Ys, n=L, axis=1)[:, :n] + np.sqrt(sigma2)[:, None] * rng.standard_normal((s, n))
        r = y[None, :] - y_s
    # the covariance of y depends on the draw, the record and L alone: the force's and a phenomenon's latent
    # draws of one parameter draw share it (equal to rounding), so a Toeplitz inverse built for one serves both
    keys = [(id(model), n, dt, L, row.tobytes()) for row in theta]
    alpha = solve_covariance(c_yy, r, keys=keys)
    # an independent check on the period-L covariance (two FFTs): refine once where the residual is not small
    res = r - _apply(lam_y, sigma2, alpha, L)
    bad = np.linalg.norm(res, axis=1) > RESIDUAL_TOL * np.linalg.norm(r, axis=1)
    for i in np.flatnonzero(bad):
        alpha[i] += _fallback_solve(c_yy[i], res[i], PCG_TOL, keys[i])
    z = z + spfft.irfft(spfft.rfft(alpha, n=L, axis=1) * cross, n=L, axis=1)[:, :n]
    return z - z.mean(axis=1, keepdims=True)


def solve_covariance(c, r, tol: float = PCG_TOL, maxiter: int = PCG_MAX_ITER, keys=None) -> np.ndarray:
    """``T_i⁻¹ r_i`` for the symmetric positive-definite Toeplitz matrices ``T_i`` with first rows ``c_i``.

    Preconditioned conjugate gradients, batched over rows: the Toeplitz product
    by FFT on a circulant of period ``2N`` (exact), preconditioned by T. Chan's
    optimal circulant of period ``N``, whose eigenvalues (the Fourier
    vectors' Rayleigh quotients of ``T``) are positive for a positive-definite
    ``T``.  A row stops once its residual is below ``tol`` of ``|r_i|``; the
    true residual ``r - T x`` is then recomputed (the recursive one drifts
    from it by rounding where ``T`` is ill-conditioned) and the iteration
    restarted from ``x`` once where it is not.  Rows still above ``tol``, rows
    whose residual stalls (:data:`PCG_STALL_ITER`, :data:`PCG_STALL_DROP`), or
    whose preconditioner is not positive (``T`` not positive definite to
    rounding), go to :func:`_fallback_solve` (``T``'s inverse with refinement, else
    Levinson).  Cost: four FFTs per CG iteration (lengths ``2N`` and ``N``)
    against Levinson's ``O(N²)``.

    Parameters
    ----------
    c : ndarray, shape (S, N)
        Autocovariances at lags ``0 .. N-1`` (the diagonal's noise included).
    r : ndarray, shape (S, N)
    keys : sequence of hashable, optional
        One per row: the inverse built for a row CG gave up on is kept under its key (``None``: not kept).
    """
    c = np.asarray(c, dtype=float)
    r = np.asarray(r, dtype=float)
    s, n = c.shape
    out = np.zeros((s, n))
    norm_r = np.linalg.norm(r, axis=1)
    rows = np.flatnonzero(norm_r > 0)  # a zero right-hand side has the zero solution
    levinson = rows if n < 2 else np.array([], dtype=int)
    if n >= 2 and len(rows):
        cc = c[rows]
        eig = ToeplitzInverse.embedding(cc)  # the circulant of period 2N is symmetric: real eigenvalues
        k = np.arange(n)
        chan = ((n - k) * cc + k * np.concatenate([cc[:, :1], cc[:, :0:-1]], axis=1)) / n
        eig_pre = spfft.rfft(chan, axis=1).real
        matvec = lambda x, sel: ToeplitzInverse.matvec(eig[sel], x)  # noqa: E731
        precond = lambda x, sel: spfft.irfft(spfft.rfft(x, axis=1) / eig_pre[sel], n, axis=1)  # noqa: E731
        bound = tol * norm_r[rows]
        x = np.zeros((len(rows), n))
        todo = np.flatnonzero(np.all(eig_pre > 0, axis=1))
        levinson = rows[np.setdiff1d(np.arange(len(rows)), todo)]
        for attempt in range(2):
            if len(todo) == 0:
                break
            res = r[rows[todo]] - (matvec(x[todo], todo) if attempt else 0.0)
            stalled = _pcg(x, res, todo, bound, matvec, precond, maxiter)
            todo, levinson = np.setdiff1d(todo, stalled), np.concatenate([levinson, rows[stalled]])
            true = np.linalg.norm(r[rows[todo]] - matvec(x[todo], todo), axis=1)
            todo = todo[true > bound[todo]]
        out[rows] = x
        levinson = np.concatenate([levinson, rows[todo]])
    for i in levinson:  # CG gave up
        out[i] = _fallback_solve(c[i], r[i], tol, None if keys is None else keys[i])
    return out


class ToeplitzInverse:
    """The inverse of a symmetric positive-definite Toeplitz matrix ``T`` in Gohberg–Semencul form.

    With ``g = T⁻¹ e_0`` (one Levinson recursion, :func:`scipy.linalg.solve_toeplitz`),
    ``T⁻¹ = (L_g L_g' - L_h L_h') / g_0``, where ``L_v`` is the lower-triangular
    Toeplitz matrix whose first column is ``v`` and ``h = (0, g_{N-1}, ..., g_1)``:
    applying it costs six FFTs of length ``2N``, against Levinson's ``O(N²)`` per
    right-hand side.  :meth:`solve` refines the product against the matrix solved
    with (its circulant embedding), so its accuracy does not rest on the formula's
    rounding, nor on the inverse being that matrix's.

    Parameters
    ----------
    c : ndarray, shape (N,)
        ``T``'s first row (autocovariances at lags ``0 .. N-1``).
    """

    def __init__(self, c):
        c = np.asarray(c, dtype=float)
        n = self.n = len(c)
        e0 = np.zeros(n)
        e0[0] = 1.0
        self.g = solve_toeplitz(c, e0, check_finite=False)
        self.c = c
        self.nbytes = self.g.nbytes + c.nbytes  # what a kept inverse holds (the transforms are made per solve)

    def _transforms(self):
        """``(FFT of g, FFT of h, 1 / g_0)`` on ``2N`` points."""
        n, g = self.n, self.g
        return spfft.rfft(g, 2 * n), spfft.rfft(np.concatenate([[0.0], g[:0:-1]]), 2 * n), 1.0 / g[0]

    @staticmethod
    def embedding(c) -> np.ndarray:
        """Eigenvalues of the circulant of period ``2N`` that embeds the Toeplitz matrix of first row ``c``
        (the last axis; rows of a 2-D ``c`` each)."""
        c = np.asarray(c, dtype=float)
        n = c.shape[-1]
        embed = np.zeros(c.shape[:-1] + (2 * n,))
        embed[..., :n] = c
        embed[..., n + 1 :] = c[..., :0:-1]
        return spfft.rfft(embed, axis=-1).real

    @staticmethod
    def matvec(eig, x) -> np.ndarray:
        """``T x`` for the Toeplitz matrix whose :meth:`embedding` is ``eig`` (exact; along the last axis)."""
        n = x.shape[-1]
        return spfft.irfft(spfft.rfft(x, 2 * n, axis=-1) * eig, 2 * n, axis=-1)[..., :n]

    def apply(self, r, transforms=None) -> np.ndarray:
        """``T⁻¹ r`` by the Gohberg–Semencul formula (rounding grows with ``T``'s condition number);
        ``transforms``: :meth:`_transforms`, if already made."""
        n = self.n
        g_hat, h_hat, scale = self._transforms() if transforms is None else transforms
        rev = spfft.rfft(r[::-1], 2 * n)  # L_v' r = J L_v J r (J reverses)
        a = spfft.irfft(rev * g_hat, 2 * n)[:n][::-1]
        b = spfft.irfft(rev * h_hat, 2 * n)[:n][::-1]
        out = spfft.irfft(spfft.rfft(a, 2 * n) * g_hat - spfft.rfft(b, 2 * n) * h_hat, 2 * n)[:n]
        return out * scale

    def solve(self, r, c=None, tol: float = PCG_TOL, steps: int = INVERSE_REFINE_STEPS):
        """``T_c⁻¹ r`` by :meth:`apply` and iterative refinement against ``T_c``, or ``None`` where it does
        not converge.

        ``c``: the first row of the matrix to solve with (default this inverse's own); the inverse of a
        matrix equal to it up to rounding serves, and any other only as far as the refinement converges.
        Refines until the residual is below ``tol`` of ``|r|``, or stops falling (by half a step): an
        ill-conditioned ``T`` has a residual floor above ``tol`` for any solver (a dense LU solve's
        included).  The best iterate is returned if its normwise backward error
        ``|r - T x| / (|T| |x| + |r|)`` (``|T|`` bounded by the embedding's largest eigenvalue) is below
        :data:`INVERSE_BACKWARD_TOL`, what a backward-stable solver attains; else ``None``.
        """
        r = np.asarray(r, dtype=float)
        eig = self.embedding(self.c if c is None else np.asarray(c, dtype=float))
        transforms = self._transforms()
        norm_r = np.linalg.norm(r)
        x = self.apply(r, transforms)
        best, best_norm, last = x, np.inf, np.inf
        for _ in range(steps + 1):
            res = r - self.matvec(eig, x)
            norm = np.linalg.norm(res)
            if norm < best_norm:
                best, best_norm = x, norm
            if norm <= tol * norm_r or norm > 0.5 * last:
                break
            last = norm
            x = x + self.apply(res, transforms)
        if best_norm <= tol * norm_r:
            return best
        size = np.abs(eig).max() * np.linalg.norm(best) + norm_r
        return best if best_norm <= INVERSE_BACKWARD_TOL * size else None


_inverse_cache: dict = {}
_inverse_lock = threading.Lock()  # fits may run in threads (a Dask worker's)


def _inverse(c, key) -> ToeplitzInverse:
    """The :class:`ToeplitzInverse` of ``c``, kept under ``key`` (``None``: not kept; the oldest kept ones
    are dropped beyond :data:`_INVERSE_CACHE_BYTES`)."""
    if key is not None:
        with _inverse_lock:
            hit = _inverse_cache.get(key)
        if hit is not None and hit.n == len(c):
            return hit
    inv = ToeplitzInverse(c)
    if key is not None:
        with _inverse_lock:
            while _inverse_cache and sum(v.nbytes for v in _inverse_cache.values()) + inv.nbytes > _INVERSE_CACHE_BYTES:
                _inverse_cache.pop(next(iter(_inverse_cache)))  # the oldest first
            _inverse_cache[key] = inv
    return inv


def _fallback_solve(c, r, tol: float, key) -> np.ndarray:
    """``T⁻¹ r`` where conjugate gradients gave up: by the (kept) inverse of ``T`` with refinement, else by
    Levinson recursion on ``r`` itself.  The refinement is against this ``T``: a kept inverse of another
    matrix (a key reused) gives this ``T``'s answer where it converges and Levinson's where it does not,
    so the answer never rests on the key."""
    x = _inverse(c, key).solve(r, c, tol)
    return solve_toeplitz(c, r, check_finite=False) if x is None else x


def _pcg(x, res, todo, bound, matvec, precond, maxiter) -> np.ndarray:
    """Conjugate-gradient iterations on the rows ``todo`` of ``x`` in place (``res``: their residuals).

    Returns the rows that stalled (residual above ``PCG_STALL_DROP`` of its start after
    ``PCG_STALL_ITER`` iterations), which were given up for Levinson recursion.
    """
    start = np.linalg.norm(res, axis=1)
    stalled = np.array([], dtype=int)
    z = precond(res, todo)
    p = z.copy()
    rz = np.einsum("ij,ij->i", res, z)
    for it in range(maxiter):
        q = matvec(p, todo)
        a = rz / np.einsum("ij,ij->i", p, q)
        x[todo] += a[:, None] * p
        res -= a[:, None] * q
        norm = np.linalg.norm(res, axis=1)
        keep = norm > bound[todo]
        if it + 1 == PCG_STALL_ITER:
            stall = keep & (norm > PCG_STALL_DROP * start)
            stalled, keep = todo[stall], keep & ~stall
        if not keep.any():
            return stalled
        todo, p, rz, res, start = todo[keep], p[keep], rz[keep], res[keep], start[keep]
        z = precond(res, todo)
        rz_new = np.einsum("ij,ij->i", res, z)
        p = z + (rz_new / rz)[:, None] * p
        rz = rz_new
    return stalled


def _apply(lam, sigma2, x, L):
    """``C_yy x`` for the Toeplitz block of the L-periodic covariance (L >= 2N: no wrap), rows of ``x``."""
    n = x.shape[-1]
    return spfft.irfft(spfft.rfft(x, n=L, axis=-1) * lam, n=L, axis=-1)[..., :n] + np.asarray(sigma2)[..., None] * x


def wiener_draws(model, g_latent, transfer, g_e, rng=None, mean_only: bool = False) -> np.ndarray:
    """Circular (per-bin Wiener) draws of a latent ``z(t)`` with PSD ``g_latent`` seen through ``transfer`` plus ``g_e``.

    Treats the record as periodic (module docstring): O(N log N) but the
    posterior mean is corrupted near both ends; :func:`latent_draws` is the
    exact finite-record version and uses this only as its fallback above
    :data:`EXACT_MAX_N` samples.

    Parameters
    ----------
    model : OscillatorModel
    g_latent, transfer, g_e : ndarray, shape (S, M)
        At the analysis bins: the latent's one-sided PSD, its transfer to the
        displacement (the observed DFT is ``Y = transfer * Z + E``) and the PSD
        of everything else (noise and aliases).
    rng : Generator or int, optional
    mean_only : bool

    Returns
    -------
    ndarray, shape (S, N)
        Zero-mean series.
    """
    rng = np.random.default_rng(rng)
    n, dt = model.n, model.dt
    Y = model.spectrum.Y[None, :]
    denom = np.abs(transfer) ** 2 * g_latent + g_e
    Z = g_latent * np.conj(transfer) * Y / denom
    if not mean_only:
        var = g_latent * g_e / denom / (2 * n * dt)
        z = rng.standard_normal((2,) + Z.shape)
        Z = Z + np.sqrt(var / 2) * (z[0] + 1j * z[1])
    half = np.zeros((Z.shape[0], n // 2 + 1), dtype=complex)
    half[:, model.spectrum.nu] = Z
    return np.fft.irfft(half * n, n=n, axis=1)


def snr_ratio(model, theta) -> np.ndarray:
    """The paper's Fig. 5 ratio per draw: force PSD over the PSD of the noise mapped into the force.

    ``(G_u) / (G_e / |H|²) = |H|² G_u / G_e``, shape (S, M).
    """
    g_u, H, g_e = wiener_terms(model, theta)
    return np.abs(H) ** 2 * g_u / g_e
