"""What the client sends and how it reads answers, against a local stub server."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import Reply, Stub
from reflectance_client import Client, ReflectanceError
from test_retry import VALUES, _evaluate, _npy_reply


def test_requests_ask_for_npy_and_send_json(stub: Stub) -> None:
    stub.replies = [_npy_reply(VALUES)]
    with Client(stub.url) as c:
        _evaluate(c)
    seen = stub.seen[0]
    assert seen.method == "POST" and seen.path == "/v1/evaluate"
    assert seen.headers["accept"] == "application/x-npy"
    assert seen.headers["content-type"] == "application/json"
    assert json.loads(seen.body) == {
        "model": "lambert",
        "dtype": "float32",
        "directions": {"pairs": {"wi": [[0.0, 0.0, 1.0]], "wo": [[0.0, 0.0, 1.0]]}},
    }


def test_a_shape_that_contradicts_x_shape_is_refused(stub: Stub) -> None:
    reply = _npy_reply(VALUES)
    reply.headers["X-Shape"] = "2,3"
    stub.replies = [reply]
    with Client(stub.url) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)
    assert caught.value.type == "urn:reflectance-client:unexpected-response"


def test_merl_layout_request_and_shape(stub: Stub) -> None:
    # The full layout is 1,458,000 pairs, above the test command's work limit, so its request
    # and decoding are checked here; the layout's values are checked live in
    # test_cook_torrance.py on the bins' lower edges.
    values = np.zeros((90, 90, 180, 3), dtype=np.float32)
    values[1, 2, 3] = [1.0, 2.0, 3.0]
    reply = _npy_reply(values)
    reply.headers.update(
        {
            "X-Directions": "merl",
            "X-Sampling": "bin_lower_edge",
            "X-Components": "diffuse,specular",
            "X-Reciprocal": "true",
        }
    )
    stub.replies = [reply]
    with Client(stub.url) as c:
        table = c.evaluate("ward", directions="merl")
    assert json.loads(stub.seen[0].body)["directions"] == {"merl": {}}
    assert table.shape == (90, 90, 180, 3) and table.values[1, 2, 3].tolist() == [1.0, 2.0, 3.0]
    assert table.metadata["sampling"] == "bin_lower_edge" and table.metadata["directions"] == "merl"
    assert table.metadata["components"] == ["diffuse", "specular"]
    assert table.metadata["reciprocal"] is True and table.metadata["shape"] == [90, 90, 180, 3]


def test_merl_file(stub: Stub, tmp_path) -> None:  # type: ignore[no-untyped-def]
    content = b"\x5a\x00\x00\x00\x5a\x00\x00\x00\xb4\x00\x00\x00" + b"\x00" * 64
    stub.replies = [Reply(200, content, {"Content-Type": "application/x-merl-binary"})]
    path = tmp_path / "ward.binary"
    with Client(stub.url) as c:
        assert c.merl_file("ward", {"alpha_x": 0.2}, path=path) == content
    assert path.read_bytes() == content
    seen = stub.seen[0]
    assert seen.headers["accept"] == "application/x-merl-binary"
    assert json.loads(seen.body) == {
        "model": "ward",
        "params": {"alpha_x": 0.2},
        "directions": {"merl": {}},
    }


def test_json_answers_are_decoded_to_the_requested_dtype(stub: Stub) -> None:
    body = {
        "model": "lambert",
        "precision": "reference",
        "shape": [2, 1, 3],
        "dtype": "float32",
        "values": [0.5, 0.25, 0.125, 1.0, 2.0, 4.0],
        "timing": {"eval_ms": 0.5, "encode_ms": 0.1},
    }
    stub.replies = [Reply(200, json.dumps(body).encode(), {"Content-Type": "application/json"})]
    with Client(stub.url) as c:
        table = c.evaluate("lambert", wi=[[0, 0, 1]], wo=[[0, 0, 1]], transfer="json")
    assert stub.seen[0].headers["accept"] == "application/json"
    assert table.values.dtype == np.float32 and table.shape == (2, 1, 3)
    assert table.values[1, 0].tolist() == [1.0, 2.0, 4.0]
    # Without a Server-Timing header the JSON body's timing is used.
    assert table.timing.eval_ms == 0.5 and table.timing.encode_ms == 0.1
    assert "values" not in table.metadata and "timing" not in table.metadata


def test_an_npy_of_another_dtype_is_refused(stub: Stub) -> None:
    stub.replies = [_npy_reply(VALUES.astype(np.float64))]
    with Client(stub.url) as c:
        with pytest.raises(ReflectanceError) as caught:
            _evaluate(c)  # asks for the default float32
    assert caught.value.type == "urn:reflectance-client:unexpected-response"
    assert "float64" in caught.value.detail
