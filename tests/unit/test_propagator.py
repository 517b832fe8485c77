"""The closed-form inner-loop propagator against the matrix exponential of the augmented system.

The reference exponential is computed by mpmath at 40 significant digits: scipy's ``expm`` itself
is only good to about 1e-10 of the state on the stiffest loops here (its value of the settled ramp
coefficient L/ki wanders in the 11th digit from one step length to the next)."""

import mpmath
import numpy as np
import pytest

from components.control.propagator import ramp_propagator
from components.converters import ConverterDatasheet, design_gains

STEPS_S = np.geomspace(1e-7, 1.0, 141)


def _expm_coefficients(kp, ki, inductance_h, tau):
    m = np.zeros((4, 4))
    m[:2, :2] = [[-kp / inductance_h, ki / inductance_h], [-1.0, 0.0]]
    m[:2, 2] = [kp / inductance_h, 1.0]
    m[2, 3] = 1.0
    with mpmath.workdps(40):
        e = mpmath.expm(mpmath.matrix(m.tolist()) * mpmath.mpf(float(tau)))
        return np.array([float(e[r, c]) for r in range(2) for c in range(4)])


def _loops():
    ds = ConverterDatasheet.default()
    g = design_gains(ds)
    yield "fc design", g["fc_kpc"], g["fc_kic"], ds.fc_inductance_h
    yield "bat design", g["bat_kpc"], g["bat_kic"], ds.bat_inductance_h
    w = 2 * np.pi * 1000.0
    for zeta in (0.2, 0.7, 0.999999, 1.000001, 3.0):  # under-, near-critically and over-damped
        yield f"zeta {zeta}", 2 * zeta * w * 1e-4, w * w * 1e-4, 1e-4
    yield "thesis-scale slow loop", 0.5, 20.0, 1e-3


@pytest.mark.parametrize("name, kp, ki, inductance_h", list(_loops()), ids=lambda v: str(v))
def test_that_the_closed_form_propagator_equals_the_matrix_exponential_to_1e_10(name, kp, ki, inductance_h):
    # The coefficients act on quantities of very different size (i in A, z in A s, r0 in A, s in
    # A/s), so compare what they do: the end state for a start of unit size in the loop's own
    # scales, |i| = |r0| = 1, |z| = 1/w and |s| = w with w = sqrt(ki/L) its natural frequency,
    # worst sign combination, relative to the end state's own size where it exceeds 1 (a long
    # ramp carries the state far): an error of 1e-10 is then 1e-10 of the state.
    w = np.sqrt(ki / inductance_h)
    unit_input = np.array([1.0, 1.0 / w, 1.0, w])
    row_scale = np.array([1.0, w])  # z' in units of 1/w
    worst = 0.0
    for tau in STEPS_S:
        exact = _expm_coefficients(kp, ki, inductance_h, tau)
        diff = np.array(ramp_propagator(kp, ki, inductance_h, tau)) - exact
        size = np.maximum(1.0, (np.abs(exact.reshape(2, 4)) @ unit_input) * row_scale)
        state_error = (np.abs(diff.reshape(2, 4)) @ unit_input) * row_scale / size
        worst = max(worst, float(state_error.max()))
    assert worst < 1e-10, f"{name}: largest state error {worst:.2e} per unit state"


def test_that_a_loop_without_integral_gain_is_still_exact():
    for tau in STEPS_S[::10]:
        exact = _expm_coefficients(0.5, 0.0, 1e-4, tau)
        ours = np.array(ramp_propagator(0.5, 0.0, 1e-4, tau))
        assert np.allclose(ours, exact, rtol=1e-8, atol=1e-12 * max(1.0, np.abs(exact).max()))
