"""Small SE(2) helpers; a pose is (x, y, theta) with theta in radians."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap to [-pi, pi); works on floats and numpy arrays alike."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def compose(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """a ∘ b: the pose b expressed in a's frame, mapped to the world."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2]))


def inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap_angle(-a[2]))


def relative(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """a⁻¹ ∘ b: b seen from a."""
    return compose(inverse(a), b)


def transform_points(pose: tuple[float, float, float], pts: np.ndarray) -> np.ndarray:
    """Map (N, 2) points from the pose's frame to the world."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return pts @ rot.T + np.array([pose[0], pose[1]])
