"""SE(2) helpers on (..., 3) arrays of (x_m, y_m, yaw_rad), vectorised over leading axes."""

from __future__ import annotations

import numpy as np


def wrap_rad(angle_rad: np.ndarray | float) -> np.ndarray:
    """Angle(s) wrapped to [−π, π)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ⊕ b: pose b, expressed in a's frame, moved into a's parent frame."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_rad(a[..., 2] + b[..., 2])], axis=-1)


def invert(a: np.ndarray) -> np.ndarray:
    """⊖a, so that compose(a, invert(a)) is the identity."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap_rad(-a[..., 2])], axis=-1)


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """⊖a ⊕ b: pose b seen from pose a."""
    return compose(invert(a), b)
