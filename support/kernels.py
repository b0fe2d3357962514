"""Shared numerical kernels: one RK4 step and one zero-order-hold discretization.

Every simulator of the suite that needs a classical Runge-Kutta step (the plant alone, the
ideal loop, the DSP loop's plant sub-steps) or an exact ZOH model of a linear plant uses
these, so there is one implementation to test.
"""

from __future__ import annotations

import numba
import numpy as np


#: Stage times of the classical RK4 step as fractions of the step h, and in half steps (for
#: inputs tabulated every h/2, such as the ideal loop's reference).
RK4_NODES = (0.0, 0.5, 0.5, 1.0)
RK4_HALF_STEPS = tuple(round(2 * c) for c in RK4_NODES)


@numba.njit(cache=True, inline="always")
def rk4_stage(q, s, h, k, y):
    """Stage `q` (0..3) of one classical RK4 step of ``s' = f`` over `h` [s], in place.

    The caller evaluates its own right-hand side at time t + RK4_NODES[q] h and state `y`
    into ``k[q]`` (y = s for q = 0), then calls this: for q < 3 it sets `y` to the next
    stage's state, for q = 3 it advances `s` by the step. No allocation::

        y[:] = s
        for q in range(4):
            f(t + RK4_NODES[q] * h, y, k[q])
            rk4_stage(q, s, h, k, y)

    s : ndarray (n,) the state at t; k : ndarray (4, n) the slopes; y : ndarray (n,) work.
    """
    n = s.shape[0]
    if q < 3:
        c = h * RK4_NODES[q + 1]
        for j in range(n):
            y[j] = s[j] + c * k[q, j]
    else:
        for j in range(n):
            s[j] += h / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``x' = A x + B u`` over one sample.

    Built on python-control's ``sample_system(..., method='zoh')``.

    Parameters
    ----------
    A : ndarray (n, n)  state matrix [1/s]
    B : ndarray (n, m)  input matrix
    T : float  [s]  sample period (> 0)

    Returns
    -------
    Ad : ndarray (n, n)  ``exp(A T)``
    Bd : ndarray (n, m)  ``int_0^T exp(A s) ds B``
    """
    import control

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    sysd = control.sample_system(control.ss(A, B, np.eye(n), np.zeros((n, m))), T, method="zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)
