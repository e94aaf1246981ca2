"""Splitting the area of interest into N sections of equal free area (the thesis' "patches").

Sections are strips across the longer side of the region's bounding box, cut at quantiles of the
free cells' coordinate so that each holds the same number of free cells. Pure numpy.
"""

from __future__ import annotations

import numpy as np


def split_sections(region: np.ndarray, n: int) -> list[np.ndarray]:
    """``n`` disjoint bool masks whose union is ``region``; empty list for an empty region."""
    if n < 1:
        raise ValueError(f"need at least one section, got {n}")
    rows, cols = np.nonzero(region)
    if rows.size == 0:
        return []
    along_cols = np.ptp(cols) >= np.ptp(rows)
    coord = cols if along_cols else rows
    cuts = np.quantile(coord, np.linspace(0, 1, n + 1)[1:-1]) if n > 1 else np.array([])
    index = np.searchsorted(cuts, coord, side="right")
    sections = []
    for k in range(n):
        mask = np.zeros_like(region, dtype=bool)
        mask[rows[index == k], cols[index == k]] = True
        if mask.any():
            sections.append(mask)
    return sections
