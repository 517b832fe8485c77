"""Exact transition coefficients of a PI current loop driven by a ramp, in closed form.

The converters' inner loops are the linear system x = (i, z)

    L di/dt = kp (r - i) + ki z,        dz/dt = r - i,        r(t) = r0 + s t,

i.e. dx/dt = A x + B r with A = [[-kp/L, ki/L], [-1, 0]] and B = [kp/L, 1]. Over a piece of length
tau the state moves to

    x(tau) = Phi x(0) + Gamma1 r0 + Gamma2 s,
    Phi = exp(A tau),  Gamma1 = int_0^tau exp(A u) du B,  Gamma2 = int_0^tau exp(A u) (tau - u) du B,

which is the first two rows of the exponential of the 4x4 augmented matrix [[A, B, 0], [0, 0, 1],
[0, 0, 0]]. Computing that with ``scipy.linalg.expm`` costs ~15 us per call and BLAS threads; here the
2x2 exponential is written out (Cayley-Hamilton), with plain floats:

    exp(A tau) = exp(sigma tau) [cosh(delta tau) I + tau sinhc(delta tau) (A - sigma I)],
    sigma = tr(A)/2, delta^2 = sigma^2 - det(A)

(cos/sinc where delta^2 < 0; sinhc(x) = sinh(x)/x stays exact at the critically damped delta = 0).
The integrals follow from A^-1: Gamma1 = A^-1 (Phi - I) B, Gamma2 = A^-1 (A^-1 (Phi - I) - tau I) B.
A is badly scaled (ki/L ~ 4e7 against 1), so the algebra is done on the balanced matrix D A D^-1 with
D = diag(1, sqrt(ki/L)); for short pieces, where the inverse loses digits to cancellation, the
Taylor series is summed instead. Agreement with the matrix exponential is checked to 1e-10 in
``tests/unit/test_propagator.py`` over step lengths from 1e-7 s to 1 s.
"""

from __future__ import annotations

import math

_SERIES_BELOW = 0.25
"""Use the Taylor series where |A_balanced| tau is below this (then 16 terms reach 1e-17)."""
_SERIES_TERMS = 16


def _damped_cosh_sinhc(sigma: float, d2: float, tau: float) -> tuple[float, float]:
    """(exp(sigma tau) cosh(delta tau), exp(sigma tau) tau sinhc(delta tau)) for delta^2 = d2 (cos and
    sinc where d2 < 0), written so that neither factor overflows on its own."""
    if d2 >= 0.0:
        delta = math.sqrt(d2)
        x = delta * tau
        if x < 1e-4:
            x2 = x * x
            e = math.exp(sigma * tau)
            return e * (1.0 + x2 / 2.0 + x2 * x2 / 24.0), e * tau * (1.0 + x2 / 6.0 + x2 * x2 / 120.0)
        e_fast = math.exp(sigma * tau + x)  # exp((sigma + delta) tau), the slower-decaying mode
        rest = math.exp(-2.0 * x)
        return 0.5 * e_fast * (1.0 + rest), -0.5 * e_fast * math.expm1(-2.0 * x) / delta
    x = math.sqrt(-d2) * tau
    e = math.exp(sigma * tau)
    if x < 1e-4:
        x2 = x * x
        return e * (1.0 - x2 / 2.0 + x2 * x2 / 24.0), e * tau * (1.0 - x2 / 6.0 + x2 * x2 / 120.0)
    return e * math.cos(x), e * tau * math.sin(x) / x


def ramp_propagator(kp: float, ki: float, inductance_h: float, tau: float) -> tuple[float, ...]:
    """Coefficients (Phi00, Phi01, G1_0, G2_0, Phi10, Phi11, G1_1, G2_1) of the inner loop over a
    piece of ``tau`` seconds, so that i' = c0 i + c1 z + c2 r0 + c3 s and z' = c4 i + c5 z + c6 r0
    + c7 s."""
    a11 = -kp / inductance_h
    a12 = ki / inductance_h
    b0 = kp / inductance_h
    if a12 <= 0.0:
        return _proportional_only(a11, b0, tau)
    # balanced coordinates: zb = g z, so Ab = [[a11, w], [-w, 0]] with w = g = sqrt(ki/L)
    w = math.sqrt(a12)
    bb0, bb1 = b0, w  # D B
    if (abs(a11) + w) * tau < _SERIES_BELOW:
        p00, p01, p10, p11, g10, g11, g20, g21 = _series(a11, w, bb0, bb1, tau)
    else:
        sigma = 0.5 * a11
        ch, sh = _damped_cosh_sinhc(sigma, (sigma - w) * (sigma + w), tau)
        p00 = ch + sh * (a11 - sigma)
        p01 = sh * w
        p10 = -sh * w
        p11 = ch - sh * sigma
        # Ab^-1 = (1/w^2) [[0, -w], [w, a11]]
        inv_w2 = 1.0 / (w * w)

        def solve(v0: float, v1: float) -> tuple[float, float]:
            return -w * v1 * inv_w2, (w * v0 + a11 * v1) * inv_w2

        # F1 = Ab^-1 (Phi - I), applied to B; then F2 = Ab^-1 (F1 - tau I) B
        q0 = (p00 - 1.0) * bb0 + p01 * bb1
        q1 = p10 * bb0 + (p11 - 1.0) * bb1
        g10, g11 = solve(q0, q1)
        g20, g21 = solve(g10 - tau * bb0, g11 - tau * bb1)
    # back to z = zb / w: Phi = D^-1 Phib D, Gamma = D^-1 Gammab
    return (p00, p01 * w, g10, g20, p10 / w, p11, g11 / w, g21 / w)


def _series(a11: float, w: float, b0: float, b1: float, tau: float) -> tuple[float, ...]:
    """Phi = sum (A tau)^k/k!, Gamma1 = sum A^k tau^(k+1)/(k+1)! B, Gamma2 = sum A^k tau^(k+2)/(k+2)! B
    for the balanced A = [[a11, w], [-w, 0]]."""
    # running power P = A^k tau^k / k!, as 2x2 (m00, m01, m10, m11)
    m00, m01, m10, m11 = 1.0, 0.0, 0.0, 1.0
    p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0
    s00, s01, s10, s11 = tau, 0.0, 0.0, tau  # sum A^k tau^(k+1)/(k+1)!
    t00, t01, t10, t11 = tau * tau / 2.0, 0.0, 0.0, tau * tau / 2.0  # sum A^k tau^(k+2)/(k+2)!
    for k in range(1, _SERIES_TERMS):
        c = tau / k
        m00, m01, m10, m11 = ((a11 * m00 + w * m10) * c, (a11 * m01 + w * m11) * c, -w * m00 * c, -w * m01 * c)
        p00 += m00
        p01 += m01
        p10 += m10
        p11 += m11
        f1 = tau / (k + 1)
        f2 = tau * tau / ((k + 1) * (k + 2))
        s00 += m00 * f1
        s01 += m01 * f1
        s10 += m10 * f1
        s11 += m11 * f1
        t00 += m00 * f2
        t01 += m01 * f2
        t10 += m10 * f2
        t11 += m11 * f2
    return (p00, p01, p10, p11, s00 * b0 + s01 * b1, s10 * b0 + s11 * b1, t00 * b0 + t01 * b1, t10 * b0 + t11 * b1)


def _proportional_only(a11: float, b0: float, tau: float) -> tuple[float, ...]:
    """ki = 0: i follows a first-order lag, z integrates r - i (closed form, expm1 for accuracy)."""
    if a11 == 0.0:  # no gain at all: i held, z integrates r - i
        return (1.0, 0.0, 0.0, 0.0, -tau, 1.0, tau, tau * tau / 2.0)
    lam = a11
    e = math.exp(lam * tau)
    em1 = math.expm1(lam * tau)  # e - 1
    # i' = e i + (b0/lam) em1 r0 + b0 (em1/lam - tau)/lam s
    phi1 = em1 / lam  # int_0^tau e^{lam u} du
    phi2 = (phi1 - tau) / lam  # int_0^tau e^{lam u} (tau - u) du
    g10, g20 = b0 * phi1, b0 * phi2
    # z' = z + int (r - i): i(u) = e^{lam u} i + b0 (phi1(u) r0 + phi2(u) s)
    int_e = phi1
    int_phi1 = phi2  # int_0^tau phi1(u) du = (int e - tau)/lam = phi2
    int_phi2 = (int_phi1 - tau * tau / 2.0) / lam
    return (e, 0.0, g10, g20, -int_e, 1.0, tau - b0 * int_phi1, tau * tau / 2.0 - b0 * int_phi2)
