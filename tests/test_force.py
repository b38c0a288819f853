"""The exact finite-record force conditional (vida_bayes.fit.force) against dense Gaussian algebra and the truth."""
import numpy as np
import pytest

from vida_bayes.cards import load_card
from vida_bayes.fit import force as F
from vida_bayes.fit.model import OscillatorModel
from vida_bayes.simulate import red_psd, simulate_oscillator, white_psd

FPS = 30.0


def _model(omega0, gamma, psd, duration, sigma, seed):
    """A model on simulated data and one parameter draw near the truth (knots from the periodogram)."""
    r = simulate_oscillator(omega0, gamma, psd, duration, FPS, sigma, rng=seed)
    m = OscillatorModel(r.y, 1 / FPS, load_card("generic_oscillator"))
    theta = m.pack(omega0, gamma, sigma, m.knots_from_data(omega0, gamma, sigma))[None]
    return r, m, theta


def _dense_covariances(m, theta, n_freq=160001, chunk=20000):
    """``C_yy``, ``C_zy``, ``C_zz`` (N × N) by quadrature of the spectra over [0, Nyquist] (no FFT, no periodisation).

    Trapezoid rule on a uniform grid, accumulated in chunks of frequencies;
    with 160001 points its own error is a few 1e-6 of the conditional mean.
    """
    n, dt = m.n, m.dt
    f = np.linspace(0.0, 0.5 / dt, n_freq)
    f[0] = f[1] / 2
    w = np.full(n_freq, f[2] - f[1])
    w[[0, -1]] /= 2
    omega = 2 * np.pi * f
    g_u, H, g_e = F.wiener_terms(m, theta, omega=omega)
    g_u, H, g_e = g_u[0], H[0], g_e[0]
    g_n = 2 * dt * np.exp(theta[0, 2]) ** 2
    s_y = (np.abs(H) ** 2 * g_u + (g_e - g_n)) * w  # oscillator and aliases; the noise goes on the diagonal
    s_z = g_u * w
    q = g_u * np.conj(H) * w  # cross-spectrum E[z(t+τ) y(t)]
    lags = np.arange(n)
    c_y, c_z, c_zy_pos, c_zy_neg = (np.zeros(n) for _ in range(4))
    for k in range(0, n_freq, chunk):
        sl = slice(k, k + chunk)
        ph = omega[None, sl] * lags[:, None] * dt
        cos, sin = np.cos(ph), np.sin(ph)
        c_y += cos @ s_y[sl]
        c_z += cos @ s_z[sl]
        c_zy_pos += cos @ q[sl].real - sin @ q[sl].imag  # lags 0, 1, ...
        c_zy_neg += cos @ q[sl].real + sin @ q[sl].imag  # lags 0, -1, ...
    i, j = np.meshgrid(lags, lags, indexing="ij")
    d = i - j
    C_yy = c_y[np.abs(d)] + np.exp(theta[0, 2]) ** 2 * np.eye(n)
    C_zz = c_z[np.abs(d)]
    C_zy = np.where(d >= 0, c_zy_pos[np.abs(d)], c_zy_neg[np.abs(d)])
    return C_yy, C_zy, C_zz


def test_exact_conditional_equals_the_dense_gaussian_conditional():
    r, m, theta = _model(2 * np.pi * 0.8, 0.5, red_psd(2000.0, 0.3, 5 / 3), 200 / FPS, 0.05, seed=3)
    assert m.n == 200
    C_yy, C_zy, C_zz = _dense_covariances(m, theta)
    y = m.y - m.y.mean()
    K = np.linalg.solve(C_yy, C_zy.T).T
    center = np.eye(m.n) - 1.0 / m.n  # draws are returned with their record mean removed
    mean_dense = center @ (K @ y)
    cov_dense = center @ (C_zz - K @ C_zy.T) @ center
    mean = F.force_draws(m, theta, mean_only=True, method="exact")[0]
    scale = np.sqrt(np.mean(mean_dense**2))
    # measured: largest 1e-4 (the first sample; 8e-7 with L = 32 N: the periodisation of the force's
    # long-range covariance on the L = 8 N grid), median 2e-6 of the rms
    err = np.abs(mean - mean_dense) / scale
    assert err.max() < 3e-4 and np.median(err) < 1e-5, (err.max(), np.median(err))
    # Matheron's rule: the spread of the draws is the dense posterior covariance (Monte Carlo, 3000 draws:
    # relative error of a standard deviation about 1.3 %)
    u = F.force_draws(m, np.repeat(theta, 3000, axis=0), rng=5, method="exact")
    sd, sd_dense = u.std(axis=0), np.sqrt(np.diag(cov_dense))
    assert np.max(np.abs(sd / sd_dense - 1)) < 0.06
    assert abs(np.mean(sd / sd_dense) - 1) < 0.01
    lag = 3  # and the correlation between neighbours
    c_emp = np.mean((u[:, :-lag] - u[:, :-lag].mean(0)) * (u[:, lag:] - u[:, lag:].mean(0)), axis=0)
    c_dense = np.diag(cov_dense, lag)
    assert np.max(np.abs(c_emp - c_dense)) < 0.08 * np.max(sd_dense) ** 2
    # the mean of the draws is the conditional mean
    assert np.max(np.abs(u.mean(axis=0) - mean_dense)) < 5 * np.max(sd_dense) / np.sqrt(3000)
    # the circular filter is not the finite-record conditional: it differs most at the ends
    circ = F.force_draws(m, theta, mean_only=True, method="circular")[0]
    ends = np.r_[0:15, m.n - 15 : m.n]
    assert np.sqrt(np.mean((circ - mean_dense)[ends] ** 2)) > 0.3 * scale


def test_the_record_ends_follow_the_truth_where_the_circular_filter_fails():
    r, m, theta = _model(2 * np.pi * 0.8, 0.5, red_psd(2000.0, 0.3, 5 / 3), 60, 0.05, seed=21)
    truth = r.u_bandlimited - r.u_bandlimited.mean()
    f = np.fft.rfftfreq(m.n, m.dt)

    def band(x):  # 0.4-3 Hz: around the resonance, where the data speak
        X = np.fft.rfft(x)
        X[(f > 3.0) | (f < 0.4)] = 0
        return np.fft.irfft(X, n=m.n)

    e = int(2 * FPS)
    first, last = slice(0, e), slice(m.n - e, m.n)

    def corr(method):
        mean = band(F.force_draws(m, theta, mean_only=True, method=method)[0])
        return [np.corrcoef(mean[s], band(truth)[s])[0, 1] for s in (first, last)]

    exact, circular = corr("exact"), corr("circular")
    # measured: exact 0.99 / 0.98, circular -0.06 / 0.22
    assert min(exact) > 0.9, exact
    assert max(circular) < 0.6, circular


def test_periodisation_error_is_negligible_even_for_a_narrow_resonance(monkeypatch):
    # gamma = 0.02 1/s: the displacement's covariance decays over 2/gamma = 100 s, longer than the record
    r, m, theta = _model(2 * np.pi * 1.5, 0.02, white_psd(300.0), 60, 1e-3, seed=4)
    L = F.fine_period(m.n, m.dt, 2 * np.pi * 1.5, 0.02)[0]
    assert L >= m.n + F.PERIOD_EFOLDS / (0.01 * m.dt)
    a = F.force_draws(m, theta, mean_only=True, method="exact")[0]
    monkeypatch.setattr(F, "MIN_PERIOD_FACTOR", 32)
    monkeypatch.setattr(F, "PERIOD_EFOLDS", 28.0)
    assert F.fine_period(m.n, m.dt, 2 * np.pi * 1.5, 0.02)[0] > 1.9 * L
    b = F.force_draws(m, theta, mean_only=True, method="exact")[0]
    # measured 1e-7 .. 2e-6 over three cases (gamma 0.01 .. 0.5)
    assert np.linalg.norm(a - b) < 1e-4 * np.linalg.norm(b)


def test_fine_period_follows_the_slowest_decay():
    n, dt = 1800, 1 / FPS
    assert F.fine_period(n, dt, 5.0, 0.5)[0] >= 8 * n
    # overdamped: the slow pole decays at omega0² / gamma for gamma >> omega0
    slow = F.fine_period(n, dt, 1.0, 100.0)[0]
    assert slow >= n + F.PERIOD_EFOLDS / (0.01 * dt)
    assert F.fine_period(n, dt, 5.0, 1e-9)[0] == F.MAX_PERIOD  # clipped (memory)


def test_a_latent_seen_through_a_scaled_transfer_is_the_scaled_force():
    # eta with G_eta = G_u / c² reaching the displacement through c H has the same data spectrum: eta = u / c
    r, m, theta = _model(2 * np.pi * 0.8, 0.5, red_psd(2000.0, 0.3, 5 / 3), 20, 0.05, seed=8)
    c = -2.5

    def latent(th, omega):
        g_u, H, _ = F.wiener_terms(m, th, omega=omega)
        return g_u / c**2, c * H

    eta = F.latent_draws(m, theta, latent, mean_only=True)
    u = F.force_draws(m, theta, mean_only=True)
    np.testing.assert_allclose(eta, u / c, rtol=1e-9, atol=1e-9 * np.abs(u).max())


def test_auto_falls_back_to_the_circular_filter_for_long_records(monkeypatch):
    r, m, theta = _model(2 * np.pi * 0.8, 0.5, red_psd(2000.0, 0.3, 5 / 3), 20, 0.05, seed=9)
    assert m.n <= F.EXACT_MAX_N
    exact = F.force_draws(m, theta, rng=1)
    assert np.array_equal(exact, F.force_draws(m, theta, rng=1, method="exact"))
    monkeypatch.setattr(F, "EXACT_MAX_N", m.n - 1)
    assert np.array_equal(F.force_draws(m, theta, rng=1), F.force_draws(m, theta, rng=1, method="circular"))
    with pytest.raises(ValueError):
        F.force_draws(m, theta, method="dense")


def test_exact_draws_chunk_within_the_memory_budget(monkeypatch):
    """A draw whose covariance decays slowly needs a long fine grid: it must not set the grid of a chunk
    sized for short ones (measured: 200 draws x 4.2 M points, 6 GiB per array, killed a fit)."""
    r, m, theta = _model(5.0, 0.5, white_psd(100.0), 60, 0.02, seed=1)
    draws = np.repeat(theta, 60, axis=0)
    draws[-1, 1] = np.log(1e-9)  # one nearly undamped draw: L = MAX_PERIOD
    seen = []

    def fake_chunk(model, th, latent, y, L, rng, mean_only):
        seen.append((len(th), L))
        return np.zeros((len(th), model.n))

    monkeypatch.setattr(F, "_exact_chunk", fake_chunk)
    F._exact_draws(m, draws, None, np.random.default_rng(0), True)
    assert sum(k for k, _ in seen) == 60
    assert all(k * L <= F._CHUNK_ELEMENTS or k == 1 for k, L in seen), seen
    assert seen[-1] == (1, F.MAX_PERIOD)


def test_conjugate_gradient_solve_equals_the_dense_solve_and_levinson(monkeypatch):
    """The batched PCG Toeplitz solve against numpy's dense solve, on resonant covariances (cond up to ~1e7)."""
    from scipy.linalg import toeplitz

    n, dt = 600, 1 / FPS
    lags = np.arange(n) * dt
    rows = []
    for gamma in (0.05, 0.5, 5.0):  # slow, moderate and fast decay
        wd = np.sqrt(5.0**2 - gamma**2 / 4)
        c = np.exp(-gamma * lags / 2) * (np.cos(wd * lags) + gamma / (2 * wd) * np.sin(wd * lags))
        c[0] += 1e-6  # the tracking noise on the diagonal
        rows.append(c)
    c = np.array(rows + [rows[0]])
    rhs = np.random.default_rng(3).standard_normal((4, n))
    rhs[3] = 0.0  # a zero right-hand side stays zero
    dense = np.array([np.linalg.solve(toeplitz(ci), ri) for ci, ri in zip(c, rhs)])
    calls = []
    real_levinson = F.solve_toeplitz
    monkeypatch.setattr(F, "solve_toeplitz", lambda *a, **k: calls.append(1) or real_levinson(*a, **k))
    got = F.solve_covariance(c, rhs)
    scale = np.abs(dense).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(got - dense) / scale < 1e-7), np.max(np.abs(got - dense) / scale)
    assert np.array_equal(got[3], np.zeros(n))
    # normwise backward error |T x - r| / (|T| |x| + |r|): what a stable solver guarantees at any conditioning
    T = [toeplitz(ci) for ci in c[:3]]
    back = [np.linalg.norm(Ti @ gi - ri) / (np.linalg.norm(Ti, 2) * np.linalg.norm(gi) + np.linalg.norm(ri))
            for Ti, gi, ri in zip(T, got, rhs)]
    assert max(back) < 1e-12, back
    # the moderately and fast-decaying rows converge by conjugate gradients alone
    calls.clear()
    F.solve_covariance(c[1:3], rhs[1:3])
    assert calls == []
    # no iterations: every row falls back to Levinson recursion, with the same answer
    lev = F.solve_covariance(c, rhs, maxiter=0)
    assert len(calls) == 3 and np.all(np.abs(lev - dense) / scale < 1e-7)


def test_a_stalled_conjugate_gradient_row_goes_to_the_inverse_after_the_stall_window(monkeypatch):
    """A boat-like covariance (a wave spectrum's cut-off, hull zeros, nine decades of range): CG's
    residual hardly falls, so after PCG_STALL_ITER iterations the row goes to the matrix's inverse (not
    after 2 x PCG_MAX_ITER), built by one Levinson recursion (for e_0); the refined answer has a stable
    solver's backward error and a residual no larger than Levinson recursion's on the right-hand side
    (measured: 2.7e-8 against 6.8e-6 of |r|; a dense LU solve's 3.1e-8)."""
    from scipy.linalg import toeplitz

    n, length = 600, 4800
    f = np.fft.rfftfreq(length, 0.1)
    spec = np.zeros_like(f)
    spec[1:] = f[1:] ** -5 * np.exp(-1.25 * (0.15 / f[1:]) ** 4) * np.sinc(3 * f[1:]) ** 2
    c = (np.fft.irfft(spec / spec.max() + 1e-9, length)[:n])[None]
    rhs = np.random.default_rng(1).standard_normal((1, n))
    stalled, real_pcg = [], F._pcg
    monkeypatch.setattr(F, "_pcg", lambda *a, **k: stalled.append(real_pcg(*a, **k)) or stalled[-1])
    levinson = []
    real_levinson = F.solve_toeplitz
    monkeypatch.setattr(F, "solve_toeplitz", lambda *a, **k: levinson.append(1) or real_levinson(*a, **k))
    got = F.solve_covariance(c, rhs)
    assert len(stalled) == 1 and stalled[0].tolist() == [0]  # given up in the first attempt, no restart
    assert levinson == [1]
    T = toeplitz(c[0])
    assert np.linalg.norm(T @ got[0] - rhs[0]) / (np.linalg.norm(T, 2) * np.linalg.norm(got[0])) < 1e-12
    by_levinson = real_levinson(c[0], rhs[0], check_finite=False)
    assert np.linalg.norm(T @ got[0] - rhs[0]) <= np.linalg.norm(T @ by_levinson - rhs[0])
    assert np.allclose(got[0], by_levinson, rtol=0, atol=1e-4 * np.abs(by_levinson).max())


def test_the_toeplitz_inverse_is_kept_per_key_and_never_trusted_blindly(monkeypatch):
    """ToeplitzInverse (Gohberg–Semencul) against numpy's inverse; a second solve under the same key needs
    no Levinson recursion; under a key reused for another matrix the answer is still right: refined against
    that matrix, and solved by Levinson recursion where the kept inverse does not converge."""
    from scipy.linalg import toeplitz

    n = 300
    lags = np.arange(n) / FPS
    c = np.exp(-0.3 * lags) * np.cos(5.0 * lags)
    c[0] += 1e-4
    inv = F.ToeplitzInverse(c)
    eye = np.eye(n)
    dense = np.linalg.inv(toeplitz(c))
    by_formula = np.array([inv.apply(e) for e in eye]).T
    assert np.abs(by_formula - dense).max() < 1e-9 * np.abs(dense).max()
    rhs = np.random.default_rng(2).standard_normal((1, n))
    monkeypatch.setattr(F, "_inverse_cache", {})
    levinson, real_levinson = [], F.solve_toeplitz
    monkeypatch.setattr(F, "solve_toeplitz", lambda *a, **k: levinson.append(1) or real_levinson(*a, **k))
    first = F.solve_covariance(c[None], rhs, maxiter=0, keys=["draw 0"])
    again = F.solve_covariance(c[None], 2 * rhs, maxiter=0, keys=["draw 0"])
    assert levinson == [1] and np.allclose(again, 2 * first, rtol=1e-10, atol=0)
    assert np.allclose(first[0], dense @ rhs[0], rtol=1e-8, atol=0)
    # the key now names another matrix: one near the first is still solved by refinement (the kept inverse
    # is then a preconditioner); one far from it (50 times larger: the refinement diverges) by Levinson
    near = c.copy()
    near[0] += 1e-5
    got = F.solve_covariance(near[None], rhs, maxiter=0, keys=["draw 0"])
    assert levinson == [1] and np.allclose(got[0], np.linalg.solve(toeplitz(near), rhs[0]), rtol=1e-8, atol=0)
    far = 50 * c
    got = F.solve_covariance(far[None], rhs, maxiter=0, keys=["draw 0"])
    assert levinson == [1, 1]
    assert np.allclose(got[0], np.linalg.solve(toeplitz(far), rhs[0]), rtol=1e-8, atol=0)


def test_the_kept_inverses_serve_a_fit_folders_second_pass_over_its_draws(monkeypatch):
    """A fit folder solves with each draw's covariance twice (the force's draws, then the phenomenon's, at least
    200 draws each, in the same order): the second pass needs no Levinson recursion, and the cache holds 200
    kept inverses at the longest record the exact draws take (EXACT_MAX_N)."""
    n, draws = 64, 200
    lags = np.arange(n) / FPS
    rng = np.random.default_rng(4)
    rows = [np.exp(-0.3 * lags) * np.cos((4.0 + 0.01 * k) * lags) + np.eye(n)[0] * 1e-4 for k in range(draws)]
    rhs = rng.standard_normal((draws, n))
    monkeypatch.setattr(F, "_inverse_cache", {})
    levinson, real_levinson = [], F.solve_toeplitz
    monkeypatch.setattr(F, "solve_toeplitz", lambda *a, **k: levinson.append(1) or real_levinson(*a, **k))
    keys = [f"draw {k}" for k in range(draws)]
    for _ in range(2):
        F.solve_covariance(np.array(rows), rhs, maxiter=0, keys=keys)
    assert len(levinson) == draws
    assert F.ToeplitzInverse(rows[0]).nbytes == 16 * n
    assert F._INVERSE_CACHE_BYTES >= draws * 16 * F.EXACT_MAX_N  # room for one pass over the draws
