"""Second-order multivariate Taylor arithmetic ("jets").

A :class:`Jet` carries a value, its gradient and its Hessian with respect to ``n``
independent variables. Evaluating the plant's right-hand side on jets gives the
exact first and second derivatives at a point (no finite-difference error), which
is what the centre-manifold derivation needs: the linearisation and the quadratic
terms of the Taylor expansion, eq. (6) of Ji & Gao (1993).
"""
from __future__ import annotations

import math
from typing import Union

import numpy as np

Number = Union[float, int]


class Jet:
    """Truncated Taylor polynomial of order two: ``value + g.dx + dx.H.dx / 2``."""

    __slots__ = ('value', 'grad', 'hess')
    __array_ufunc__ = None  # numpy scalars defer to Jet's operators

    def __init__(self, value: float, grad: np.ndarray, hess: np.ndarray) -> None:
        self.value = float(value)
        self.grad = grad
        self.hess = hess

    @classmethod
    def constant(cls, value: float, n: int) -> 'Jet':
        return cls(value, np.zeros(n), np.zeros((n, n)))

    @classmethod
    def variables(cls, point) -> list['Jet']:
        """One jet per coordinate of ``point``: the independent variables."""
        n = len(point)
        eye = np.eye(n)
        return [cls(v, eye[i].copy(), np.zeros((n, n))) for i, v in enumerate(point)]

    def _lift(self, other: Union['Jet', Number]) -> 'Jet':
        if isinstance(other, Jet):
            return other
        return Jet.constant(float(other), self.grad.size)

    def _compose(self, f0: float, f1: float, f2: float) -> 'Jet':
        """Chain rule for a scalar function with f(v), f'(v), f''(v) given."""
        g = self.grad
        return Jet(f0, f1 * g, f1 * self.hess + f2 * np.outer(g, g))

    def __add__(self, other):
        o = self._lift(other)
        return Jet(self.value + o.value, self.grad + o.grad, self.hess + o.hess)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.value, -self.grad, -self.hess)

    def __sub__(self, other):
        return self + (-self._lift(other))

    def __rsub__(self, other):
        return self._lift(other) - self

    def __mul__(self, other):
        o = self._lift(other)
        cross = np.outer(self.grad, o.grad)
        return Jet(self.value * o.value,
                   self.value * o.grad + o.value * self.grad,
                   self.value * o.hess + o.value * self.hess + cross + cross.T)

    __rmul__ = __mul__

    def reciprocal(self) -> 'Jet':
        v = self.value
        return self._compose(1.0 / v, -1.0 / (v * v), 2.0 / (v * v * v))

    def __truediv__(self, other):
        return self * self._lift(other).reciprocal()

    def __rtruediv__(self, other):
        return self._lift(other) * self.reciprocal()

    def __pow__(self, p: Number):
        if isinstance(p, Jet):
            raise TypeError('Jet ** Jet is not supported')
        v = self.value
        return self._compose(v ** p, p * v ** (p - 1), p * (p - 1) * v ** (p - 2))


# Elementary functions on jets. The model takes them as a namespace (``math`` for floats,
# this module for jets), so one set of equations serves both simulation and derivation.


def sin(x: Jet) -> Jet:
    s, c = math.sin(x.value), math.cos(x.value)
    return x._compose(s, c, -s)


def cos(x: Jet) -> Jet:
    s, c = math.sin(x.value), math.cos(x.value)
    return x._compose(c, -s, -c)


def tan(x: Jet) -> Jet:
    t = math.tan(x.value)
    sec2 = 1.0 + t * t
    return x._compose(t, sec2, 2.0 * t * sec2)


def sqrt(x: Jet) -> Jet:
    r = math.sqrt(x.value)
    return x._compose(r, 0.5 / r, -0.25 / (r * x.value))
