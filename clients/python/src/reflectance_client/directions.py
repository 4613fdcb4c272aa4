"""Builders of the ``directions`` object of ``/v1/evaluate`` (and of ``/v1/fit``'s data).

Every builder returns the plain JSON object the contract defines, so a hand-written dict works
wherever one of these does. Angles are radians; directions are unit vectors in the local frame
(normal +z, tangent +x).
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

#: A ``directions`` JSON object: exactly one of the keys of :data:`KINDS`.
Directions = Dict[str, Any]
#: An axis: ``axis(start, stop, count)``, a dict in the contract's form, a number, or values.
AxisLike = Union[Mapping[str, Any], float, Sequence[float], npt.NDArray[np.floating[Any]]]

#: The direction-set kinds and the axes (or arrays) each holds, in the answer's axis order.
KINDS: Dict[str, tuple[str, ...]] = {
    "pairs": ("wi", "wo"),
    "angle_pairs": ("theta_i", "phi_i", "theta_o", "phi_o"),
    "grid": ("theta_i", "phi_i", "theta_o", "phi_o"),
    "isotropic_grid": ("theta_i", "theta_o", "phi_d"),
    "rusinkiewicz": ("theta_h", "theta_d", "phi_d"),
    "merl": (),
}

#: The MERL database layout: θh, θd, φd bins.
MERL_SHAPE = (90, 90, 180)


def axis(start: float, stop: float, count: int) -> Dict[str, Any]:
    """``count`` evenly spaced nodes from ``start`` to ``stop``, both included (server-side)."""
    return {"start": float(start), "stop": float(stop), "count": int(count)}


def to_axis(value: AxisLike) -> Dict[str, Any]:
    """An axis in the contract's form; numbers and arrays become ``{"values": [...]}``."""
    if isinstance(value, Mapping):
        return dict(value)
    values = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if values.ndim != 1:
        raise ValueError(f"an axis is one-dimensional, got shape {values.shape}")
    return {"values": values.tolist()}


def axis_length(value: Mapping[str, Any]) -> int:
    """How many nodes an axis in the contract's form has."""
    if "values" in value:
        return len(value["values"])
    return int(value["count"])


def _vectors(name: str, value: npt.ArrayLike) -> list[list[float]]:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape [n, 3], got {array.shape}")
    return array.tolist()  # type: ignore[no-any-return]


def _angles(name: str, value: npt.ArrayLike) -> list[float]:
    array = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {array.shape}")
    return array.tolist()  # type: ignore[no-any-return]


def pairs(wi: npt.ArrayLike, wo: npt.ArrayLike) -> Directions:
    """Explicit pairs: ``wi`` and ``wo`` of shape [n, 3] (unit vectors). Answer shape [n, 3]."""
    return {"pairs": {"wi": _vectors("wi", wi), "wo": _vectors("wo", wo)}}


def angle_pairs(
    theta_i: npt.ArrayLike, phi_i: npt.ArrayLike, theta_o: npt.ArrayLike, phi_o: npt.ArrayLike
) -> Directions:
    """Pairs given by their polar and azimuthal angles (four arrays of one length n)."""
    return {
        "angle_pairs": {
            "theta_i": _angles("theta_i", theta_i),
            "phi_i": _angles("phi_i", phi_i),
            "theta_o": _angles("theta_o", theta_o),
            "phi_o": _angles("phi_o", phi_o),
        }
    }


def grid(theta_i: AxisLike, phi_i: AxisLike, theta_o: AxisLike, phi_o: AxisLike) -> Directions:
    """The Cartesian product of four axes, the last varying fastest. Shape [θi, φi, θo, φo, 3]."""
    return {
        "grid": {
            "theta_i": to_axis(theta_i),
            "phi_i": to_axis(phi_i),
            "theta_o": to_axis(theta_o),
            "phi_o": to_axis(phi_o),
        }
    }


def isotropic_grid(theta_i: AxisLike, theta_o: AxisLike, phi_d: AxisLike) -> Directions:
    """φi = 0 and φo = ``phi_d``: the slice that describes an isotropic BRDF. Shape [θi, θo, φd, 3]."""
    return {
        "isotropic_grid": {
            "theta_i": to_axis(theta_i),
            "theta_o": to_axis(theta_o),
            "phi_d": to_axis(phi_d),
        }
    }


def rusinkiewicz(theta_h: AxisLike, theta_d: AxisLike, phi_d: AxisLike) -> Directions:
    """Half/difference angles (Rusinkiewicz 1998) with φh = 0. Shape [θh, θd, φd, 3]."""
    return {
        "rusinkiewicz": {
            "theta_h": to_axis(theta_h),
            "theta_d": to_axis(theta_d),
            "phi_d": to_axis(phi_d),
        }
    }


def merl() -> Directions:
    """The 90 × 90 × 180 layout of the MERL database. Shape [90, 90, 180, 3]."""
    return {"merl": {}}


def resolve(
    directions: Union[Directions, str, None],
    wi: Union[npt.ArrayLike, None] = None,
    wo: Union[npt.ArrayLike, None] = None,
) -> Directions:
    """One ``directions`` object from either ``wi`` + ``wo`` arrays or ``directions``.

    ``directions`` may also be the name ``"merl"`` (the one set without axes).
    """
    if wi is not None or wo is not None:
        if directions is not None:
            raise ValueError("give either wi and wo, or directions, not both")
        if wi is None or wo is None:
            raise ValueError("wi and wo go together")
        return pairs(wi, wo)
    if directions is None:
        raise ValueError("no directions: give wi and wo, or directions")
    if isinstance(directions, str):
        if directions == "merl":
            return merl()
        raise ValueError(
            f"{directions!r} is not a direction set without axes; use grid(...) and friends"
        )
    if len(directions) != 1 or next(iter(directions)) not in KINDS:
        raise ValueError(
            f"directions holds exactly one of {sorted(KINDS)}, got {sorted(directions)}"
        )
    return dict(directions)


def shape(directions: Mapping[str, Any]) -> tuple[int, ...]:
    """The shape of a direction set (the answer's shape without its channel axis)."""
    ((kind, body),) = directions.items()
    if kind == "merl":
        return MERL_SHAPE
    if kind == "pairs":
        return (len(body["wi"]),)
    if kind == "angle_pairs":
        return (len(body["theta_i"]),)
    return tuple(axis_length(body[name]) for name in KINDS[kind])


def count(directions: Mapping[str, Any]) -> int:
    """How many direction pairs a set holds."""
    return math.prod(shape(directions))
