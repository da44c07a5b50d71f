"""Shared helpers of the studies' plots (matplotlib, imported only when a study writes a plot)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

#: The MR-MRAC study's colours: one per scheme, the same in Figs. 4-6.
SCHEME_COLORS = {"MRAC": "C0", "MR-MRAC": "C1", "open loop": "0.55", "target": "k"}


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def mark_times(axes: Iterable, events: Sequence[tuple[float, str]], label_axes: Iterable = ()) -> None:
    """Dotted vertical lines at the event times ``[(t, text), ...]`` on every axis of ``axes``; the texts
    are written at the top of the axes in ``label_axes``."""
    label_axes = list(label_axes)
    for a in axes:
        for t, text in events:
            a.axvline(t, color="0.35", ls=":", lw=1.0)
            if a in label_axes:
                a.annotate(text, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                           textcoords="offset points", ha="left", va="top", fontsize=7,
                           color="0.25")  # fmt: skip


def text_color(rgba) -> str:
    """Black or white, whichever reads better on a cell of colour ``rgba`` (relative luminance)."""
    r, g, b = rgba[:3]
    return "k" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.45 else "w"
