"""A convex QP in one normalised form, and its solution.

    minimise    1/2 x' H x + f' x
    subject to  A x = b,   G x <= h,   lb <= x <= ub

Matrices are dense ``numpy`` arrays or ``scipy.sparse`` matrices; vectors are 1-D arrays.
``build_*`` functions return a :class:`QP`; ``solve`` (in :mod:`.solvers`) takes a solver name.
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from coord_ros.core.errors import CoordError


class QPError(CoordError):
    """A QP is malformed (shapes that do not match)."""


@dataclass(frozen=True)
class QP:
    H: object
    f: np.ndarray
    A: object
    b: np.ndarray
    G: object
    h: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    @property
    def n(self):
        return self.f.shape[0]

    @property
    def sparse(self):
        return sp.issparse(self.H)

    def check(self):
        """Raise :class:`QPError` naming the array whose shape is wrong."""
        n = self.n
        for name, mat, rows in (('H', self.H, n), ('A', self.A, self.b.shape[0]),
                                ('G', self.G, self.h.shape[0])):
            if mat.shape != (rows, n):
                raise QPError(f'{name} has shape {mat.shape}, expected ({rows}, {n})')
        for name, vec in (('lb', self.lb), ('ub', self.ub)):
            if vec.shape != (n,):
                raise QPError(f'{name} has shape {vec.shape}, expected ({n},)')
        return self

    def residuals(self, x):
        """``(|A x - b|_inf, max(G x - h, lb - x, x - ub, 0))`` at ``x``."""
        eq = float(np.max(np.abs(self.A @ x - self.b))) if self.b.size else 0.0
        parts = [0.0]
        if self.h.size:
            parts.append(float(np.max(self.G @ x - self.h)))
        parts.append(float(np.max(self.lb - x)))
        parts.append(float(np.max(x - self.ub)))
        return eq, max(parts)


@dataclass(frozen=True)
class QPSolution:
    """What a solver returned.

    Attributes:
        x: primal solution (``None`` when not found).
        found: ``True`` if a solution satisfying the constraints was returned, ``False`` if
            the backend ran and found none, ``None`` if it was not run.
        solver: the backend that ran.
        status: the backend's status, as text.
        solve_time: wall seconds inside the backend call.
        build_time: wall seconds spent preparing its input (conversions, row scaling).
    """

    x: object
    found: object
    solver: str
    status: str
    solve_time: float
    build_time: float = 0.0
