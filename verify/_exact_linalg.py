"""Exact rational linear algebra for certificate checking: no floats, no solver.

Everything here works on lists of lists of :class:`~fractions.Fraction` and is used on the
proof path of :mod:`verify.sos`:

- :func:`symmetry_violation` and :func:`psd_violation` (exact ``L D L^T``) decide whether
  a rational Gram matrix is symmetric positive semidefinite;
- :func:`solve_consistent` solves a square or rectangular rational system exactly (any
  solution of a consistent, possibly rank-deficient system), used by the exact projection
  of rounded Gram matrices onto the coefficient-matching affine space.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence

__all__ = [
    "FractionMatrix",
    "symmetry_violation",
    "ldl_t",
    "psd_violation",
    "solve_consistent",
]

FractionMatrix = list[list[Fraction]]


def symmetry_violation(Q: Sequence[Sequence[Fraction]]) -> str | None:
    """Why ``Q`` is not a symmetric square matrix, or ``None`` if it is.

    Parameters
    ----------
    Q
        Rational matrix (rows of Fractions).

    Returns
    -------
    str or None
        A message naming the first offending entry, ``None`` for a symmetric matrix.
    """
    n = len(Q)
    for i, row in enumerate(Q):
        if len(row) != n:
            return f"row {i} has {len(row)} entries, expected {n} (matrix must be square)"
    for i in range(n):
        for j in range(i + 1, n):
            if Q[i][j] != Q[j][i]:
                return (
                    f"entry ({i},{j}) = {_show(Q[i][j])} differs from entry "
                    f"({j},{i}) = {_show(Q[j][i])} (matrix must be symmetric)"
                )
    return None


def ldl_t(Q: Sequence[Sequence[Fraction]]) -> tuple[FractionMatrix, list[Fraction]]:
    """Exact ``Q = L D L^T`` of a symmetric PSD rational matrix, diagonal pivots in order.

    Symmetric Gaussian elimination without row exchanges: at step ``k`` the pivot
    ``d_k`` is the ``(k, k)`` entry of the current Schur complement. ``Q`` is PSD iff every
    pivot is ``>= 0`` and, whenever a pivot is ``0``, the rest of its row in the Schur
    complement is ``0`` too (a PSD matrix with a zero diagonal entry has a zero row, and
    Schur complements of PSD matrices are PSD). Then ``L`` is unit lower triangular and
    ``D = diag(d) >= 0``.

    Parameters
    ----------
    Q
        Symmetric rational matrix (only the upper triangle is read).

    Returns
    -------
    (L, D)
        ``L`` unit lower triangular (rows of Fractions), ``D`` the list of pivots.

    Raises
    ------
    ValueError
        If ``Q`` is not PSD; the message names the failing pivot or entry.
    """
    n = len(Q)
    # Working copy of the upper triangle; A[i][j] for j >= i is the Schur complement entry.
    A = [[Fraction(Q[i][j]) for j in range(n)] for i in range(n)]
    L: FractionMatrix = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    D: list[Fraction] = [Fraction(0)] * n
    for k in range(n):
        row_k = A[k]
        d = row_k[k]
        if d < 0:
            raise ValueError(f"LDL^T pivot {k} = {_show(d)} < 0 (matrix is not PSD)")
        if d == 0:
            for j in range(k + 1, n):
                if row_k[j] != 0:
                    raise ValueError(
                        f"LDL^T pivot {k} = 0 but entry ({k},{j}) of its Schur complement is "
                        f"{_show(row_k[j])} != 0 (a PSD matrix with a zero pivot has a zero row)"
                    )
            continue
        D[k] = d
        for i in range(k + 1, n):
            a_ki = row_k[i]
            if a_ki == 0:
                continue
            l_ik = a_ki / d
            L[i][k] = l_ik
            row_i = A[i]
            for j in range(i, n):
                a_kj = row_k[j]
                if a_kj:
                    row_i[j] -= l_ik * a_kj
    return L, D


def psd_violation(Q: Sequence[Sequence[Fraction]]) -> str | None:
    """Why the symmetric rational matrix ``Q`` is not PSD (exact ``L D L^T``), or ``None``.

    The matrix must already be known to be symmetric (see :func:`symmetry_violation`).
    """
    try:
        ldl_t(Q)
    except ValueError as err:
        return str(err)
    return None


def solve_consistent(
    M: Sequence[Sequence[Fraction]], r: Sequence[Fraction]
) -> list[Fraction] | None:
    """One exact solution ``y`` of ``M y = r``, or ``None`` if the system is inconsistent.

    Gauss-Jordan elimination over the rationals; free variables (rank deficiency) are set
    to zero. ``M`` may be rectangular.

    Parameters
    ----------
    M
        Rational ``rows x cols`` matrix.
    r
        Right-hand side, ``rows`` Fractions.
    """
    rows = len(M)
    cols = len(M[0]) if rows else 0
    A = [[Fraction(x) for x in M[i]] + [Fraction(r[i])] for i in range(rows)]
    pivots: list[tuple[int, int]] = []
    prow = 0
    for c in range(cols):
        sel = next((i for i in range(prow, rows) if A[i][c] != 0), None)
        if sel is None:
            continue
        A[prow], A[sel] = A[sel], A[prow]
        piv_row = A[prow]
        inv = 1 / piv_row[c]
        piv_row[:] = [x * inv if x else x for x in piv_row]
        nz = [j for j in range(c, cols + 1) if piv_row[j] != 0]
        for i in range(rows):
            if i == prow:
                continue
            f = A[i][c]
            if f == 0:
                continue
            row_i = A[i]
            for j in nz:
                row_i[j] -= f * piv_row[j]
        pivots.append((prow, c))
        prow += 1
        if prow == rows:
            break
    for i in range(prow, rows):
        if A[i][cols] != 0:
            return None
    y = [Fraction(0)] * cols
    for i, c in pivots:
        y[c] = A[i][cols]
    return y


def _show(x: Fraction) -> str:
    x = Fraction(x)
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"
