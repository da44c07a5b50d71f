"""python-control's return tuples (``K, S, E = lqr(...)``, ``X, L, G = care(...)``) that carry a status.

Each result unpacks and indexes like python-control's three-tuple, and has a ``status`` attribute
(``int32``, a :class:`~jaxctl.lti.RiccatiStatus`) that does not unpack, so ``K, S, E = jaxctl.lqr(...)`` keeps
working while ``jax.jit(jaxctl.lqr)(...).status`` says whether the solve inside ``jit`` succeeded. They
are pytrees (``jit``/``vmap`` return them) and pass to :func:`jaxctl.raise_if_failed`.
"""

from __future__ import annotations

import jax

from .._status import Status

__all__ = ["CareResult", "DareResult", "LQEResult", "LQRResult", "RiccatiStatus"]


class RiccatiStatus(Status):
    """Outcome of a Riccati solve (``status`` of ``RiccatiSolution``, ``CareResult``, ``LQRResult``, ...)."""

    SUCCESS = 0
    MAX_ITER = 1
    NONFINITE = 2
    NOT_STABILISING = 3
    INACCURATE = 4

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "success",
            1: "Riccati solve: the iteration did not converge within max_iter",
            2: "Riccati solve: the solution is not finite (is (A, B) stabilisable and R nonsingular?)",
            3: "Riccati solve: the closed loop A - B G is not stable: (A, B) is not stabilisable or "
            "(Q, A) has modes on the stability boundary that are not detectable",
            4: "Riccati solve: the residual is large (ill-conditioned problem)",
        }


class _TupleWithStatus:
    """Base: ``fields`` unpack in order; ``status`` is an attribute, not an element."""

    fields: tuple[str, ...] = ()
    status_enum = RiccatiStatus

    def __init__(self, *values, status):
        if len(values) != len(self.fields):
            raise TypeError(f"{type(self).__name__} takes {len(self.fields)} values, got {len(values)}")
        for name, value in zip(self.fields, values):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "status", status)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        jax.tree_util.register_pytree_node(
            cls,
            lambda r: ((*(getattr(r, f) for f in r.fields), r.status), None),
            lambda _, leaves: cls(*leaves[:-1], status=leaves[-1]),
        )

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def _values(self) -> tuple:
        return tuple(getattr(self, f) for f in self.fields)

    def __iter__(self):
        return iter(self._values())

    def __len__(self) -> int:
        return len(self.fields)

    def __getitem__(self, index):
        return self._values()[index]

    def __repr__(self) -> str:
        parts = ", ".join(f"{f}={getattr(self, f)!r}" for f in (*self.fields, "status"))
        return f"{type(self).__name__}({parts})"


class CareResult(_TupleWithStatus):
    """``X (n, n)`` solution, ``L (n,)`` closed-loop eigenvalues of ``A - B G``, ``G (m, n)`` gain;
    ``status`` of the solve."""

    fields = ("X", "L", "G")


class DareResult(_TupleWithStatus):
    """``X (n, n)`` solution, ``L (n,)`` closed-loop eigenvalues of ``A - B G``, ``G (m, n)`` gain;
    ``status`` of the solve."""

    fields = ("X", "L", "G")


class LQRResult(_TupleWithStatus):
    """``K (m, n)`` gain of ``u = -K x``, ``S (n, n)`` Riccati solution, ``E (n,)`` eig of ``A - B K``;
    ``status`` of the Riccati solve."""

    fields = ("K", "S", "E")


class LQEResult(_TupleWithStatus):
    """``L (n, p)`` estimator gain, ``P (n, n)`` error covariance, ``E (n,)`` eigenvalues of ``A - L C``;
    ``status`` of the Riccati solve."""

    fields = ("L", "P", "E")
