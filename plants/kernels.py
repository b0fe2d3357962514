"""Shared numerical kernels: one RK4 step and one zero-order-hold discretization.

Every simulator of the suite that needs a classical Runge-Kutta step or an exact
ZOH model of a linear plant uses these, so there is one implementation to test.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def rk4_step(f, t, y, h, args):
    """One classical 4th-order Runge-Kutta step of ``y' = f(t, y, args)``.

    Parameters
    ----------
    f : numba-compiled function ``f(t, y, args) -> ndarray``  (a Python function works too
        when called outside numba)
    t : float  [s]  time at the start of the step
    y : ndarray  state at ``t`` (not modified)
    h : float  [s]  step
    args : tuple  extra arguments passed to ``f`` unchanged

    Returns
    -------
    ndarray  state at ``t + h``
    """
    k1 = f(t, y, args)
    k2 = f(t + 0.5 * h, y + 0.5 * h * k1, args)
    k3 = f(t + 0.5 * h, y + 0.5 * h * k2, args)
    k4 = f(t + h, y + h * k3, args)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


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
