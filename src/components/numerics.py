"""Small numerical tools the component models need at initialisation, in plain Python.

The models solve a few scalar equations once (the battery's capacity factor, the ultracapacitor's
initial charge). A bracketed root finder here keeps ``scipy`` out of the FMUs' start-up: importing
``scipy.optimize`` costs a quarter of a second per process, more than the rest of an FMU's set-up.
"""

from __future__ import annotations

from collections.abc import Callable


def bracketed_root(
    f: Callable[[float], float], low: float, high: float, xtol: float = 1e-12, max_iterations: int = 200
) -> float:
    """A root of ``f`` in [low, high], where f(low) and f(high) differ in sign.

    Regula falsi with the Illinois modification (superlinear on smooth functions) and a bisection
    whenever it would not halve the bracket in two steps, so it never does worse than bisection.
    Raises ValueError if the ends do not bracket a root."""
    f_low, f_high = f(low), f(high)
    if f_low == 0.0:
        return low
    if f_high == 0.0:
        return high
    if (f_low < 0) == (f_high < 0):
        raise ValueError(f"f({low}) = {f_low} and f({high}) = {f_high} do not bracket a root")
    side = 0
    width = high - low
    for _ in range(max_iterations):
        width = high - low
        x = (low * f_high - high * f_low) / (f_high - f_low)
        if not low < x < high:
            x = 0.5 * (low + high)
        f_x = f(x)
        if f_x == 0.0:
            return x
        if (f_x < 0) == (f_low < 0):
            low, f_low = x, f_x
            if side == -1:
                f_high *= 0.5
            side = -1
        else:
            high, f_high = x, f_x
            if side == 1:
                f_low *= 0.5
            side = 1
        if high - low <= xtol + 4e-16 * abs(x):
            return 0.5 * (low + high)
        if high - low > 0.5 * width:  # slow progress: bisect once
            mid = 0.5 * (low + high)
            f_mid = f(mid)
            if f_mid == 0.0:
                return mid
            if (f_mid < 0) == (f_low < 0):
                low, f_low = mid, f_mid
            else:
                high, f_high = mid, f_mid
            side = 0
    return 0.5 * (low + high)


def solve_linear(matrix: list[list[float]], rhs: list[float]) -> list[float]:
    """The solution x of matrix @ x = rhs for a small square system (Gaussian elimination with
    partial pivoting). Raises ValueError if the matrix is singular."""
    n = len(rhs)
    a = [[float(v) for v in row] + [float(b)] for row, b in zip(matrix, rhs, strict=True)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(a[r][col]))
        if a[pivot][col] == 0.0:
            raise ValueError("the linear system is singular")
        a[col], a[pivot] = a[pivot], a[col]
        for r in range(col + 1, n):
            factor = a[r][col] / a[col][col]
            for c in range(col, n + 1):
                a[r][c] -= factor * a[col][c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (a[r][n] - sum(a[r][c] * x[c] for c in range(r + 1, n))) / a[r][r]
    return x
