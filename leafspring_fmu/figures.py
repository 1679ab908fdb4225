"""The one way figures are made and written here: matplotlib's object API (a
``Figure`` without pyplot state, so runs in threads of one process can draw at the same
time) and an atomic PNG write beside the results.

matplotlib is the ``plot`` extra: it is imported when a figure is made, so the model and
the FMU work without it.
"""
from __future__ import annotations

from pathlib import Path

from .export import atomic_open


def new_figure(width_in: float = 7.0, height_in: float = 5.0, layout: str = "constrained"):
    """An empty ``matplotlib.figure.Figure`` of ``width_in`` × ``height_in`` inches."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError("figures need matplotlib: pip install 'leafspring-fmu[plot]'") from None
    return Figure(figsize=(width_in, height_in), layout=layout)


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG to ``path`` (its folder is created), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi)
    return path
