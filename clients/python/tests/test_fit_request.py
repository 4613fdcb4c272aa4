"""What Client.fit sends (multipart or inline JSON) and how it reads the answer, on a stub.

The live /v1/fit tests are in ../tests_fit/ (the route does not exist yet).
"""

from __future__ import annotations

import io
import json
from email.message import Message
from email.parser import BytesParser
from email.policy import HTTP

import numpy as np
import pytest

from conftest import Reply, Stub
from reflectance_client import Client, isotropic_grid

ANSWER = {
    "metric": "e2",
    "data": {"measurements": 4, "valid": 4, "used": 4},
    "fits": [
        {
            "model": "lambert",
            "params": {"albedo": [0.2, 0.4, 0.6]},
            "errors": {"e2": 0.0, "e1": 0.0, "rel_rms": 0.0},
            "cost_ns": {"fast": 0.8, "reference": 0.9},
            "iterations": 3,
            "evaluations": 12,
            "time_ms": 0.5,
            "converged": True,
        }
    ],
    "pareto": ["lambert"],
    "recommendation": None,
}


def _fit_reply() -> Reply:
    return Reply(200, json.dumps(ANSWER).encode(), {"Content-Type": "application/json"})


def _parts(content_type: str, body: bytes) -> dict[str, Message]:
    message = BytesParser(policy=HTTP).parsebytes(
        f"Content-Type: {content_type}\r\n\r\n".encode() + body
    )
    assert message.is_multipart()
    return {
        part.get_param("name", header="content-disposition"): part  # type: ignore[misc]
        for part in message.iter_parts()
    }


def test_merl_file_goes_as_the_data_part(stub: Stub) -> None:
    stub.replies = [_fit_reply()]
    merl = b"\x5a\x00\x00\x00" * 3 + bytes(range(256)) * 4  # any bytes: the client passes them on
    with Client(stub.url) as c:
        result = c.fit(
            ["lambert", {"model": "ward", "fixed": {"variant": "original"}}],
            merl=merl,
            metric="e1",
            samples=1000,
            seed=3,
            tolerance=0.02,
        )
    seen = stub.seen[0]
    assert seen.path == "/v1/fit" and seen.headers["content-type"].startswith("multipart/form-data")
    parts = _parts(seen.headers["content-type"], seen.body)
    assert list(parts) == ["request", "data"]
    request = json.loads(parts["request"].get_payload(decode=True))
    assert parts["request"].get_content_type() == "application/json"
    assert request == {
        "models": ["lambert", {"model": "ward", "fixed": {"variant": "original"}}],
        "metric": "e1",
        "samples": 1000,
        "seed": 3,
        "tolerance": 0.02,
        "data": {"format": "merl"},
    }
    assert parts["data"].get_payload(decode=True) == merl
    assert (result.metric, result.pareto, result.recommendation) == ("e2", ["lambert"], None)
    assert result.best()["params"]["albedo"] == [0.2, 0.4, 0.6]
    assert result.data["valid"] == 4


def test_merl_path(stub: Stub, tmp_path) -> None:  # type: ignore[no-untyped-def]
    stub.replies = [_fit_reply()]
    path = tmp_path / "m.binary"
    path.write_bytes(b"merl bytes")
    with Client(stub.url) as c:
        c.fit("all", merl=str(path))
    parts = _parts(stub.seen[0].headers["content-type"], stub.seen[0].body)
    assert parts["data"].get_payload(decode=True) == b"merl bytes"
    assert json.loads(parts["request"].get_payload(decode=True))["models"] == "all"


def test_arrays_go_as_an_npy_part_with_their_directions(stub: Stub) -> None:
    stub.replies = [_fit_reply()]
    theta = np.linspace(0.0, 1.4, 10)
    values = np.random.default_rng(0).uniform(0.0, 1.0, (10, 10, 2, 3))
    directions = isotropic_grid(theta, theta, [0.0, 1.0])
    with Client(stub.url) as c:
        c.fit(["cook_torrance"], values=values, directions=directions, weights=np.ones(200))
    parts = _parts(stub.seen[0].headers["content-type"], stub.seen[0].body)
    request = json.loads(parts["request"].get_payload(decode=True))
    assert request["data"]["format"] == "npy" and request["data"]["directions"] == directions
    assert request["data"]["weights"] == [1.0] * 200
    assert parts["data"].get_content_type() == "application/x-npy"
    sent = np.load(io.BytesIO(parts["data"].get_payload(decode=True)), allow_pickle=False)
    np.testing.assert_array_equal(sent, values)
    assert sent.dtype == np.dtype("<f8")


def test_a_few_values_go_inline(stub: Stub) -> None:
    stub.replies = [_fit_reply()]
    wi = np.array([[0.0, 0.0, 1.0]])
    with Client(stub.url) as c:
        c.fit(["lambert"], values=[[0.1, 0.2, 0.3]], wi=wi, wo=wi)
    seen = stub.seen[0]
    assert seen.headers["content-type"] == "application/json"
    assert json.loads(seen.body)["data"] == {
        "directions": {"pairs": {"wi": [[0.0, 0.0, 1.0]], "wo": [[0.0, 0.0, 1.0]]}},
        "values": [[0.1, 0.2, 0.3]],
    }


def test_fit_arguments_are_checked() -> None:
    c = Client("http://127.0.0.1:9")  # never contacted
    wi = [[0.0, 0.0, 1.0]]
    with pytest.raises(ValueError):
        c.fit(["lambert"])
    with pytest.raises(ValueError):
        c.fit(["lambert"], merl=b"x", values=[[0, 0, 0]], wi=wi, wo=wi)
    with pytest.raises(ValueError):
        c.fit(["lambert"], values=[[0.1, 0.2]], wi=wi, wo=wi)
