"""The paper's numbers (§3.1, §3.2, §4.1) against independent computations."""
import numpy as np
from scipy import integrate

from vida_bayes import oscillator as osc


def test_c_shape_is_81_over_52_by_quadrature_for_any_length():
    for length in (1.0, 2.7, 13.0):
        num = integrate.quad(lambda h: osc.beam_shape(h, length), 0, length)[0]
        den = integrate.quad(lambda h: osc.beam_shape(h, length) ** 2, 0, length)[0]
        assert abs(num / den - 81 / 52) < 1e-10
        assert abs(osc.beam_shape(length, length) - 1.0) < 1e-12
    assert osc.c_shape() == 81 / 52


def test_half_power_width_tends_to_gamma_for_small_gamma():
    omega0 = 5.0
    for gamma, tol in ((0.01, 1e-4), (0.1, 1e-3), (0.5, 2e-2)):
        width = osc.half_power_width(omega0, gamma)
        # independent: dense grid of |H|^2
        w = np.linspace(0.01, 2 * omega0, 2_000_001)
        h2 = osc.transfer_power(w, omega0, gamma)
        above = w[h2 >= h2.max() / 2]
        assert abs((above[-1] - above[0]) - width) < 1e-4
        assert abs(width / gamma - 1) < tol
    # and it is *not* gamma for heavy damping (the paper's caveat)
    assert abs(osc.half_power_width(5.0, 3.0) / 3.0 - 1) > 0.03


def test_rho2_is_eq4_and_phase_matches_tan_formula():
    w = np.linspace(0.1, 20, 500)
    omega0, gamma, m = 4.0, 0.7, 2.5
    rho2 = osc.rho2(w, omega0, gamma, mass=m)
    assert np.allclose(rho2, 1 / (m**2 * ((w**2 - omega0**2) ** 2 + gamma**2 * w**2)))
    theta = osc.phase(w, omega0, gamma)
    away = np.abs(w - omega0) > 1e-6
    assert np.allclose(np.tan(theta[away]), -gamma * w[away] / (omega0**2 - w[away] ** 2))
    assert np.all((theta <= 0) & (theta >= -np.pi))
    assert abs(osc.phase(omega0, omega0, gamma) + np.pi / 2) < 1e-12
    assert np.allclose(theta, np.angle(osc.transfer_function(w, omega0, gamma)))


def test_forced_sinusoid_response_matches_eq3_in_time_domain():
    # x'' + gamma x' + w0^2 x = F sin(w t): steady state amplitude rho F, phase theta (Eq. 3)
    from scipy.integrate import solve_ivp

    omega0, gamma, F, w = 3.0, 0.4, 2.0, 2.5
    sol = solve_ivp(lambda t, s: [s[1], F * np.sin(w * t) - gamma * s[1] - omega0**2 * s[0]], (0, 200), [0, 0],
                    t_eval=np.linspace(150, 200, 5001), rtol=1e-10, atol=1e-12)
    expected = np.sqrt(osc.rho2(w, omega0, gamma)) * F * np.sin(w * sol.t + osc.phase(w, omega0, gamma))
    assert np.max(np.abs(sol.y[0] - expected)) < 1e-6
