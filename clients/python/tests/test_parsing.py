"""Header parsers, direction builders and the transfer choice (no server needed)."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import pytest

from reflectance_client import RetryPolicy, ServerTiming, angle_pairs, axis, grid, merl, pairs
from reflectance_client import directions as dirs
from reflectance_client.retry import retry_after_seconds
from reflectance_client.transfer import choose, dtype_name


def test_server_timing() -> None:
    t = ServerTiming.parse('eval;dur=2.41, encode;dur=1.10, cache;desc="hit, warm", db;dur=53')
    assert dict(t) == {"eval": 2.41, "encode": 1.10, "cache": 0.0, "db": 53.0}
    assert t.eval_ms == 2.41 and t.encode_ms == 1.10 and t.descriptions == {"cache": "hit, warm"}
    assert dict(ServerTiming.parse(None)) == {} and ServerTiming.parse("").eval_ms is None


def test_retry_after() -> None:
    now = datetime(2026, 12, 20, 12, 0, 0, tzinfo=timezone.utc)
    assert retry_after_seconds("3") == 3.0
    assert retry_after_seconds("Sun, 20 Dec 2026 12:00:07 GMT", now) == 7.0
    assert retry_after_seconds("Sun, 20 Dec 2026 11:00:00 GMT", now) == 0.0
    assert retry_after_seconds("soon") is None and retry_after_seconds(None) is None


def test_retry_policy() -> None:
    p = RetryPolicy(retries=2, backoff=1.0, max_wait=10.0, jitter=0.0)
    assert p.wait(0, None) == 1.0 and p.wait(1, None) == 2.0 and p.wait(2, None) is None
    assert p.wait(0, 4.0) == 4.0  # Retry-After above the backoff wins
    assert p.wait(0, 11.0) is None  # beyond max_wait: give up


def test_direction_builders_and_shapes() -> None:
    wi = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    assert pairs(wi, wi) == {"pairs": {"wi": wi.tolist(), "wo": wi.tolist()}}
    assert dirs.shape(pairs(wi, wi)) == (2,)
    assert dirs.shape(angle_pairs([0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0], [0, 0, 0])) == (3,)
    g = grid(axis(0, 1, 4), 0.5, [0.1, 0.2], np.linspace(0, 1, 5))
    assert g["grid"]["phi_i"] == {"values": [0.5]} and g["grid"]["theta_i"]["count"] == 4
    assert dirs.shape(g) == (4, 1, 2, 5) and dirs.count(g) == 40
    assert dirs.shape(merl()) == (90, 90, 180)
    assert dirs.resolve("merl") == merl()
    with pytest.raises(ValueError):
        pairs(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError):
        dirs.resolve(merl(), wi=wi, wo=wi)
    with pytest.raises(ValueError):
        dirs.resolve({"spiral": {}})


def test_transfer_choice_and_dtypes() -> None:
    assert choose("json", 10**6, "float32") == "json" and choose("npy", 1, "float64") == "npy"
    # The measured sizes: JSON is not smaller even for one value of any dtype.
    for dtype in ("float16", "float32", "float64"):
        assert choose("auto", 3, dtype) == "npy"
    with pytest.raises(ValueError):
        choose("xml", 3, "float32")
    assert dtype_name("<f8") == dtype_name(np.float64) == dtype_name("f64") == "float64"
    assert dtype_name("f16") == "float16" and dtype_name(None) is None
    with pytest.raises(ValueError):
        dtype_name(np.int32)
