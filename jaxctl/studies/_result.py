"""The result every study's ``run()`` returns: :class:`StudyResult` with its :class:`Claim` entries."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from .._internal.report import dumps

__all__ = ["Claim", "StudyResult", "claims_from_dicts"]


@dataclass(frozen=True)
class Claim:
    """One claim of the source text: a stable short ``name`` id, its wording, what was measured, and
    whether it holds."""

    name: str
    claim: str
    measured: str
    holds: bool

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "claim": self.claim, "measured": self.measured, "holds": self.holds}


@dataclass(frozen=True)
class StudyResult:
    """A study's numbers (``figures``), its ``claims``, its text ``table`` and the ``plots`` it wrote.

    ``to_dict()`` (and ``to_json()``, what ``jaxctl reproduce --json`` prints) is ``figures`` with
    ``"name"`` in front and ``"claims"`` (list of dicts) and ``"plots"`` (paths) added.
    """

    name: str
    figures: dict[str, Any]
    claims: tuple[Claim, ...] = ()
    table: str = ""
    plots: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "claims", tuple(self.claims))
        object.__setattr__(self, "plots", tuple(str(p) for p in self.plots))
        names = [c.name for c in self.claims]
        if len(set(names)) != len(names):
            raise ValueError(f"claim names must be unique, got {names}")
        clash = {"name", "claims", "plots", "table"} & set(self.figures)
        if clash:
            raise ValueError(f"figures may not use the reserved keys {sorted(clash)}")

    def claim(self, name: str) -> Claim:
        """The claim with id ``name``; ``KeyError`` (listing the known names) if there is none."""
        for c in self.claims:
            if c.name == name:
                return c
        raise KeyError(f"no claim {name!r} in study {self.name!r}; known: {[c.name for c in self.claims]}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            **self.figures,
            "claims": [c.to_dict() for c in self.claims],
            "plots": list(self.plots),
        }

    def to_json(self) -> str:
        """Strict JSON of :meth:`to_dict` (non-finite numbers as ``null``, see ``report.dumps``)."""
        return dumps(self.to_dict())


def claims_from_dicts(rows: Iterable[dict[str, Any]], ids: dict[str, str]) -> tuple[Claim, ...]:
    """:class:`Claim` entries from ``{claim, measured, holds}`` dicts, named by ``ids`` (claim text ->
    id); a claim text missing from ``ids`` raises ``KeyError`` (a reworded claim needs its id)."""
    out = []
    for r in rows:
        if r["claim"] not in ids:
            raise KeyError(f"claim without a name id (add it to the id table): {r['claim']!r}")
        out.append(Claim(ids[r["claim"]], r["claim"], str(r["measured"]), bool(r["holds"])))
    return tuple(out)
