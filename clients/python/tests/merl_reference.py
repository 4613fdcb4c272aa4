"""The MERL layout and ``.binary`` file made in NumPy from ``shared/formats.md`` §1.

Used to build measured-data files from known parameters for the /v1/fit tests, independently
of the server's writer.
"""

from __future__ import annotations

import math

import numpy as np

SHAPE = (90, 90, 180)
SCALES = np.array([1.0 / 1500, 1.15 / 1500, 1.66 / 1500])  # stored value × scale = f in 1/sr


def _rot_y(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([v[..., 0] * c + v[..., 2] * s, v[..., 1], v[..., 2] * c - v[..., 0] * s], -1)


def directions() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(wi, wo, valid) of every bin, flat in the file's order, sampled at the bins' lower edges.

    θh = (i/90)²·π/2, θd = j/90·π/2, φd = k/180·π, φh = 0; d = (θd, φd), wi = rot_y(d, θh),
    wo = 2(wi·h)h − wi; a bin is invalid when wi_z or wo_z < 1e-12.
    """
    i, j, k = np.meshgrid(np.arange(90), np.arange(90), np.arange(180), indexing="ij")
    theta_h = (i.ravel() / 90.0) ** 2 * (math.pi / 2)
    theta_d = j.ravel() / 90.0 * (math.pi / 2)
    phi_d = k.ravel() / 180.0 * math.pi
    d = np.stack(
        [np.sin(theta_d) * np.cos(phi_d), np.sin(theta_d) * np.sin(phi_d), np.cos(theta_d)], -1
    )
    wi = _rot_y(d, theta_h)
    h = np.stack([np.sin(theta_h), np.zeros_like(theta_h), np.cos(theta_h)], -1)
    wo = 2 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    valid = (wi[:, 2] >= 1e-12) & (wo[:, 2] >= 1e-12)
    return wi, wo, valid


def binary(values: np.ndarray, valid: np.ndarray) -> bytes:
    """The ``.binary`` file of ``values`` [1458000, 3] (1/sr); invalid bins hold −1."""
    stored = np.where(valid[:, None], values / SCALES, -1.0)
    header = np.array(SHAPE, dtype="<i4").tobytes()
    return header + np.ascontiguousarray(stored.T, dtype="<f8").tobytes()
