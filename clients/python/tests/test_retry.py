"""Retries of 503 answers, Retry-After and the bearer token, against a local stub server."""

from __future__ import annotations

import io
import json
import time

import numpy as np
import pytest

from conftest import Reply, Stub, problem_reply
from reflectance_client import Client, ReflectanceError


def _npy_reply(values: np.ndarray) -> Reply:
    buffer = io.BytesIO()
    np.save(buffer, values)
    return Reply(
        200,
        buffer.getvalue(),
        {
            "Content-Type": "application/x-npy",
            "Server-Timing": "eval;dur=1.5, encode;dur=0.25",
            "X-Shape": ",".join(map(str, values.shape)),
            "X-Model": "lambert",
        },
    )


VALUES = np.array([[0.1, 0.2, 0.3]], dtype=np.float32)


def _evaluate(c: Client):  # type: ignore[no-untyped-def]
    return c.evaluate("lambert", wi=[[0, 0, 1]], wo=[[0, 0, 1]])


def test_503_is_retried_after_retry_after(stub: Stub) -> None:
    stub.replies = [
        problem_reply(503, "overloaded", "Overloaded", "busy", retry_after="1"),
        _npy_reply(VALUES),
    ]
    with Client(stub.url, backoff=0.01) as c:
        table = _evaluate(c)
    np.testing.assert_array_equal(table.values, VALUES)
    assert table.timing == {"eval": 1.5, "encode": 0.25}
    assert len(stub.seen) == 2
    # Retry-After: 1 is a lower bound on the wait, whatever the (here tiny) backoff says.
    assert stub.seen[1].time - stub.seen[0].time >= 1.0
    assert stub.seen[0].body == stub.seen[1].body  # the same request, repeated


def test_retries_are_bounded_and_back_off(stub: Stub) -> None:
    stub.replies = [problem_reply(503, "overloaded", "Overloaded", "busy", retry_after="0")]
    with Client(stub.url, retries=3, backoff=0.05) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)
    e = caught.value
    assert e.status == 503 and e.slug == "overloaded" and e.title == "Overloaded"
    assert e.retry_after == 0.0
    assert len(stub.seen) == 4  # one request and three repeats
    gaps = np.diff([s.time for s in stub.seen])
    # The backoff doubles: at least 0.05, 0.1, 0.2 s (jitter only lengthens them).
    assert (gaps >= np.array([0.05, 0.1, 0.2]) - 1e-3).all(), gaps


def test_a_wait_beyond_the_limit_is_not_taken(stub: Stub) -> None:
    stub.replies = [problem_reply(503, "draining", "Shutting down", "bye", retry_after="120")]
    start = time.monotonic()
    with Client(stub.url, max_retry_wait=5.0) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)
    assert caught.value.retry_after == 120.0 and len(stub.seen) == 1
    assert time.monotonic() - start < 5.0


def test_other_errors_are_not_retried(stub: Stub) -> None:
    body = {
        "type": "urn:reflectance:problem:validation",
        "title": "Invalid request",
        "status": 422,
        "detail": "1 field is invalid",
        "errors": [{"pointer": "/params/albedo", "detail": "2 is outside [0, 1]"}],
    }
    stub.replies = [
        Reply(
            422,
            json.dumps(body).encode(),
            {"Content-Type": "application/problem+json", "X-Request-Id": "abc"},
        )
    ]
    with Client(stub.url) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)
    e = caught.value
    assert len(stub.seen) == 1
    assert (e.type, e.title, e.status, e.detail) == (
        "urn:reflectance:problem:validation",
        "Invalid request",
        422,
        "1 field is invalid",
    )
    assert e.pointers == ["/params/albedo"] and e.errors[0].detail == "2 is outside [0, 1]"
    assert e.request_id == "abc"


def test_an_error_without_a_problem_body_still_raises(stub: Stub) -> None:
    stub.replies = [Reply(502, b"<html>bad gateway</html>", {"Content-Type": "text/html"})]
    with Client(stub.url) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)
    assert caught.value.status == 502 and caught.value.type == "about:blank"
    assert "bad gateway" in caught.value.detail


def test_bearer_token(stub: Stub) -> None:
    stub.replies = [_npy_reply(VALUES)]
    with Client(stub.url, token="s3cret") as c:
        _evaluate(c)
    with Client(stub.url) as c:
        _evaluate(c)
    assert stub.seen[0].headers["authorization"] == "Bearer s3cret"
    assert "authorization" not in stub.seen[1].headers
