"""Small dense linear algebra for the compiled solver loops, in a fixed order (numba).

The loops call no BLAS or LAPACK: numba's ``@`` and ``np.linalg`` go through the OpenBLAS
that SciPy ships, whose kernel (and so the rounding of a dot product or a factorisation)
is chosen at run time by the CPU, which made the committed DLS numbers differ from one
x86-64 machine to another. Every sum here runs index by index, in the order written, with
no fast-math flag, so the compiled code rounds exactly as the same function run by the
Python interpreter does (``tests/test_bitwise.py`` holds them equal, bit for bit).
"""

from __future__ import annotations

import math

from numba import njit

import hretr_bench.jit  # noqa: F401 - says so on stderr when these first compile


@njit(cache=True, inline="always")
def dot(a, b):
    """sum_i a[i] b[i], summed from i = 0 up."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, nogil=True)
def damped_normal_equations(J, e, lam, A, b):
    """A = J^T J + lam I (n, n, both triangles) and b = J^T e (n,), for J (m, n), e (m,)."""
    m, n = J.shape
    for i in range(n):
        s = 0.0
        for r in range(m):
            s += J[r, i] * e[r]
        b[i] = s
        for j in range(i + 1):
            s = 0.0
            for r in range(m):
                s += J[r, i] * J[r, j]
            A[i, j] = s
            A[j, i] = s
        A[i, i] += lam


@njit(cache=True)
def damped_normal_solve(J, e, lam, A, dq):
    """dq = (J^T J + lam I)^-1 J^T e for J (m, n), e (m,), lam > 0, by Cholesky.

    ``A`` (n, n) is scratch: its lower triangle receives the Cholesky factor L of
    J^T J + lam I (symmetric positive definite for lam > 0), and ``dq`` (n,) first J^T e,
    then L^-1 J^T e, then the answer. Returns False, with ``dq`` undefined, if a pivot is
    not positive (lam too small for round-off, or not finite values).
    """
    damped_normal_equations(J, e, lam, A, dq)  # A = J^T J + lam I, dq = J^T e
    if not cholesky(A, A):  # A = L L^T, in place, column by column
        return False
    cholesky_substitute(A, dq)
    return True


@njit(cache=True, inline="always")
def cholesky_substitute(L, x):
    """x <- (L L^T)^-1 x, in place, for the Cholesky factor in ``L``'s lower triangle: the
    forward substitution L y = x, then the backward L^T x = y."""
    n = x.shape[0]
    for i in range(n):  # L y = x
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@njit(cache=True)
def cholesky(H, L):
    """The Cholesky factor of the symmetric H (n, n) into ``L``'s lower triangle, column by
    column (``L`` may be ``H`` itself: each entry is read before it is overwritten); False
    where a pivot is not positive (H not positive definite, or not finite), with ``L``
    undefined."""
    n = H.shape[0]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        pivot = math.sqrt(s)
        L[j, j] = pivot
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / pivot
    return True
