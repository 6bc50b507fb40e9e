"""A figure written as a PNG: the resolution every skyflock figure has, and its layout."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot is imported: the backend is chosen once
import matplotlib.pyplot as plt

DPI = 120


def save(fig, path: Path, about: str = "") -> Path:
    """Write ``fig`` as a PNG (``about``, e.g. its title, in the PNG's Title text) and close it.
    The figure is laid out at the PNG's own resolution: the layout's text sizes are then the
    ones the PNG draws (matplotlib keeps them per renderer), not measured a second time at
    another resolution."""
    fig.set_dpi(DPI)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, metadata={"Title": about} if about else None)
    plt.close(fig)
    return path
