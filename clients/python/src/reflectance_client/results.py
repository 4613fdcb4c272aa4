"""What the client's calls return: NumPy arrays with the answer's metadata and timings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import httpx
import numpy as np
import numpy.typing as npt

from .timing import ServerTiming


@dataclass
class Table:
    """A table answer (``/v1/evaluate``, ``/v1/albedo``, ``/v1/lut``).

    Attributes:
        values: the table, of the documented shape (channels last), in the requested dtype.
        metadata: what the server said about it (model, params, precision, components, shape,
            ...): the JSON body without its values, or the ``X-*`` headers of a binary answer.
            ``dtype`` is always NumPy's name (``float32``, ``float64``, ``float16``).
        timing: the ``Server-Timing`` durations in ms (``timing.eval_ms``, ``timing.encode_ms``).
        transfer: the format that carried it, ``"npy"`` or ``"json"``.
        headers: the answer's HTTP headers.
    """

    values: npt.NDArray[Any]
    metadata: dict[str, Any]
    timing: ServerTiming
    transfer: str
    headers: httpx.Headers = field(repr=False)

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of :attr:`values`."""
        return tuple(self.values.shape)


@dataclass
class AlbedoTable(Table):
    """A ``/v1/albedo`` answer: E per view direction, shape [n_theta, (n_phi,) 3].

    Attributes:
        errors: the error estimate of every value (same shape), when asked for with
            ``errors=True`` (the JSON answer is the only one that carries them), else None.
    """

    errors: Optional[npt.NDArray[np.float64]] = None

    @property
    def max_error(self) -> float:
        """The largest error estimate over the values."""
        return float(self.metadata["max_error"])

    @property
    def converged(self) -> bool:
        """Whether a requested tolerance was met (always true for a fixed rule)."""
        return bool(self.metadata.get("converged", True))

    @property
    def rule(self) -> dict[str, int]:
        """The quadrature rule: ``{"radial": n, "azimuthal": m}``."""
        return dict(self.metadata["rule"])


@dataclass
class Lut(Table):
    """A ``/v1/lut`` answer: shape [H, W, C] (row 0 = smallest roughness) or [N]."""

    @property
    def channels(self) -> list[str]:
        """The names of the last axis (e.g. ``["scale", "bias"]``)."""
        return list(self.metadata["channels"])

    @property
    def max_error(self) -> float:
        """The largest error estimate over the table."""
        return float(self.metadata["max_error"])


@dataclass
class FitResult:
    """A ``/v1/fit`` answer.

    Attributes:
        metric: what was minimised (``e2``, ``e1`` or ``rel_rms``).
        data: ``{"measurements", "valid", "used"}``.
        fits: one entry per model, best first in ``metric``: ``model``, ``params`` (complete, in
            the form ``evaluate`` takes), ``errors``, ``cost_ns``, ``iterations``, ...
        pareto: the names of the fits no other fit beats in both error and cost, cheapest first.
        recommendation: the cheapest fit within ``tolerance``, or None.
        body: the whole JSON answer.
        timing: the ``Server-Timing`` durations in ms (empty if the server sent none).
        headers: the answer's HTTP headers.
    """

    metric: str
    data: dict[str, Any]
    fits: list[dict[str, Any]]
    pareto: list[str]
    recommendation: Optional[dict[str, Any]]
    body: dict[str, Any]
    timing: ServerTiming
    headers: httpx.Headers = field(repr=False)

    def best(self) -> dict[str, Any]:
        """The best fit in :attr:`metric` (the first of :attr:`fits`)."""
        return self.fits[0]
