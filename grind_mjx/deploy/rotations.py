"""Rotations as axis-angle vectors (UR's poses, the twin's linear moves): numpy only."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def matrix_from_rotvec(rotvec: Sequence[float]) -> np.ndarray:
    """The rotation (3, 3) of an axis-angle vector (3,) (radians): Rodrigues' formula."""
    v = np.asarray(rotvec, np.float64)
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotvec_from_matrix(rot: np.ndarray) -> np.ndarray:
    """The axis-angle vector (3,) of a rotation (3, 3), angle in [0, pi]; at a half turn the
    axis comes from the matrix's diagonal (the sign of a half turn's axis is free)."""
    rot = np.asarray(rot, np.float64)
    cos = float(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(cos)
    if angle < 1e-12:
        return np.zeros(3)
    if math.pi - angle < 1e-6:  # sin(angle) ~ 0: from R = 2 k k^T - I
        k = np.sqrt(np.maximum((np.diag(rot) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(k))
        for j in range(3):
            if j != i:
                k[j] = math.copysign(k[j], rot[i, j] + rot[j, i])
        return k / np.linalg.norm(k) * angle
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis / (2.0 * math.sin(angle)) * angle


def interpolate(rot_a: np.ndarray, rot_b: np.ndarray, fraction: float) -> np.ndarray:
    """The rotation `fraction` (0 to 1) of the way from `rot_a` to `rot_b` (3, 3) about their
    relative axis: rot_a exp(fraction log(rot_a^T rot_b))."""
    return rot_a @ matrix_from_rotvec(fraction * rotvec_from_matrix(rot_a.T @ rot_b))
