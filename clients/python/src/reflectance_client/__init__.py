"""Python client of the ``reflectance`` BRDF service.

>>> from reflectance_client import Client
>>> with Client("http://127.0.0.1:8080") as c:          # doctest: +SKIP
...     t = c.evaluate("lambert", {"albedo": 0.5}, wi=[[0, 0, 1]], wo=[[0.6, 0, 0.8]])
...     t.values.shape, t.timing.eval_ms
((1, 3), 0.01)
"""

from .client import Client, __version__
from .directions import (
    Directions,
    angle_pairs,
    axis,
    grid,
    isotropic_grid,
    merl,
    pairs,
    rusinkiewicz,
)
from .errors import FieldIssue, ReflectanceError
from .results import AlbedoTable, FitResult, Lut, Table
from .retry import RetryPolicy
from .timing import ServerTiming

__all__ = [
    "AlbedoTable",
    "Client",
    "Directions",
    "FieldIssue",
    "FitResult",
    "Lut",
    "ReflectanceError",
    "RetryPolicy",
    "ServerTiming",
    "Table",
    "__version__",
    "angle_pairs",
    "axis",
    "grid",
    "isotropic_grid",
    "merl",
    "pairs",
    "rusinkiewicz",
]
