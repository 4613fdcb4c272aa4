"""Problems answered by the live server arrive as ReflectanceError with their members."""

from __future__ import annotations

import numpy as np
import pytest

from reflectance_client import Client, ReflectanceError, axis, grid


def test_out_of_range_parameter_and_bad_vector(client: Client) -> None:
    with pytest.raises(ReflectanceError) as caught:
        client.evaluate("cook_torrance", {"roughness": 5.0}, wi=[[0, 0, 2.0]], wo=[[0, 0, 1.0]])
    e = caught.value
    assert e.status == 422 and e.type == "urn:reflectance:problem:validation"
    assert e.slug == "validation" and e.title and e.detail
    assert set(e.pointers) == {"/params/roughness", "/directions/pairs/wi/0"}
    assert all(issue.detail for issue in e.errors)
    assert "/params/roughness" in str(e)
    assert e.request_id


def test_unknown_parameter_names_its_pointer(client: Client) -> None:
    with pytest.raises(ReflectanceError) as caught:
        client.evaluate("lambert", {"bogus": 1.0}, wi=[[0, 0, 1]], wo=[[0, 0, 1]])
    assert caught.value.status == 422 and caught.value.pointers == ["/params/bogus"]


def test_unknown_model(client: Client) -> None:
    with pytest.raises(ReflectanceError) as caught:
        client.model("no_such_model")
    assert caught.value.status == 404 and caught.value.slug == "not-found"
    with pytest.raises(ReflectanceError) as caught:
        client.evaluate("no_such_model", wi=[[0, 0, 1]], wo=[[0, 0, 1]])
    assert caught.value.status == 422 and caught.value.pointers == ["/model"]


def test_too_much_work(client: Client) -> None:
    # 2,001,000 pairs: over the default limit (2,000,000) and the test command's (100,000).
    with pytest.raises(ReflectanceError) as caught:
        client.evaluate(
            "lambert", directions=grid(axis(0, 1, 1000), [0.0], axis(0, 1, 2001), [0.0])
        )
    assert caught.value.status == 422 and caught.value.slug == "work-limit"


def test_bad_lut_and_albedo_requests(client: Client) -> None:
    with pytest.raises(ReflectanceError) as caught:
        client.lut("dfg", "cook_torrance", size=[0, 4])
    assert (
        caught.value.status == 422
        and caught.value.pointers
        and caught.value.pointers[0].startswith("/size")
    )
    with pytest.raises(ReflectanceError) as caught:
        client.albedo("lambert", {"albedo": 2.0}, theta_o=[0.5])
    assert caught.value.pointers == ["/params/albedo"]


def test_non_finite_numbers_are_refused_before_sending(client: Client) -> None:
    with pytest.raises(ValueError):
        client.evaluate("lambert", wi=np.array([[0, 0, np.nan]]), wo=[[0, 0, 1]])
    with pytest.raises(ValueError):
        client.evaluate("lambert", wi=[[0, 0, 1, 0]], wo=[[0, 0, 1]])  # not [n, 3]
