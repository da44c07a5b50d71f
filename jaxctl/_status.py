"""One status protocol for every result that can fail: ``status`` codes, messages and ``raise_if_failed``.

Every iterative or checked kernel (``solve_qp``, the Riccati family and LQR/LQE, Lyapunov equations,
the low-rank filters, Levenberg-Marquardt) returns a result with

- ``status``: an ``int32`` array (one code per problem of a batch), a member of the result's
  :class:`Status` subclass; ``SUCCESS = 0`` is the one spelling of success;
- ``iterations``: ``int32`` iterations taken, where the kernel iterates (its cap is the ``max_iter``
  argument).

Inside ``jit``/``vmap`` nothing can raise: inspect ``status``. Outside, :func:`raise_if_failed` raises
:class:`SolverError` for any result type. Codes in the enum's ``usable`` set (e.g. a QP solved to 10x looser
tolerances) pass unless ``strict=True``.
"""

from __future__ import annotations

import enum

import numpy as np

from ._internal.checks import _is_traced

__all__ = ["SolverError", "Status", "raise_if_failed"]


class SolverError(RuntimeError, ValueError):
    """A result whose status is a failure. Subclasses both ``RuntimeError`` and ``ValueError``: the
    errors that solvers (``RuntimeError``) and eager argument checks (``ValueError``) raised before."""


class Status(enum.IntEnum):
    """Base of the status enums: ``SUCCESS = 0`` in every subclass, a ``message`` per code.

    Subclasses define their members, a ``_messages()`` mapping from code to one line, and optionally
    ``_usable()``: the codes (besides ``SUCCESS``) whose result is still usable.
    """

    @classmethod
    def _messages(cls) -> dict[int, str]:
        raise NotImplementedError

    @classmethod
    def _usable(cls) -> frozenset[int]:
        return frozenset()

    @property
    def message(self) -> str:
        """One-line explanation of the status."""
        return type(self)._messages()[int(self)]

    @property
    def usable(self) -> bool:
        """``SUCCESS``, or a code whose result is still usable (``raise_if_failed`` passes it)."""
        return int(self) == 0 or int(self) in type(self)._usable()


def raise_if_failed(result, *, strict: bool = False):
    """Raise :class:`SolverError` unless every status in ``result`` passes; return ``result`` otherwise.

    Works for every result type of jaxctl (it reads ``result.status`` and the result class's
    ``status_enum``), batched or not. Call it outside ``jit`` on concrete results.

    Args:
        result: a result with a ``status`` field (``QPSolution``, ``RiccatiSolution``, ``LQRResult``, ...).
        strict: reject the enum's usable codes too (only ``SUCCESS`` passes).

    Raises:
        SolverError: a status fails; the message counts the failures and explains the first.
        TypeError: ``result`` has no status, or its status is traced (inside ``jit``).
    """

    enum_type = getattr(type(result), "status_enum", None)
    status = getattr(result, "status", None)
    if enum_type is None or status is None:
        raise TypeError(f"raise_if_failed: {type(result).__name__} carries no status")
    if _is_traced(status):
        raise TypeError(
            "raise_if_failed needs a concrete result: inside jit, return the result (or its status) and "
            "check it outside"
        )
    codes = np.atleast_1d(np.asarray(status)).ravel()
    ok = {0} if strict else {0} | set(enum_type._usable())
    bad = [int(c) for c in codes if int(c) not in ok]
    if bad:
        first = enum_type(bad[0])
        where = f"{len(bad)} of {codes.size} problems failed; first: " if codes.size > 1 else ""
        raise SolverError(f"{type(result).__name__}: {where}{first.name}: {first.message}")
    return result
