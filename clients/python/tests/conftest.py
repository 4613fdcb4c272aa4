"""Fixtures: the live server (``REFLECTANCE_URL``) and a scripted local stub server.

Tests that need the live server fail (never skip) when ``REFLECTANCE_URL`` is not set, so a
run without a server cannot pass by running nothing.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Iterator, Optional

import pytest

from reflectance_client import Client


@pytest.fixture(scope="session")
def url() -> str:
    value = os.environ.get("REFLECTANCE_URL")
    if not value:
        pytest.fail("REFLECTANCE_URL is not set: these tests run against a live reflectance server")
    return value.rstrip("/")


@pytest.fixture()
def client(url: str) -> Iterator[Client]:
    with Client(url) as c:
        yield c


@dataclass
class Reply:
    """One scripted answer of the stub server."""

    status: int
    body: bytes = b""
    headers: dict[str, str] = field(default_factory=dict)


@dataclass
class Seen:
    """One request the stub server received."""

    time: float
    method: str
    path: str
    headers: dict[str, str]
    body: bytes


class Stub:
    """A tiny HTTP server on 127.0.0.1 answering from a script; the last reply repeats."""

    def __init__(self) -> None:
        self.replies: list[Reply] = []
        self.seen: list[Seen] = []
        stub = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def _answer(self) -> None:
                length = int(self.headers.get("Content-Length", "0"))
                body = self.rfile.read(length) if length else b""
                stub.seen.append(
                    Seen(
                        time.monotonic(),
                        self.command,
                        self.path,
                        {k.lower(): v for k, v in self.headers.items()},
                        body,
                    )
                )
                index = min(len(stub.seen), len(stub.replies)) - 1
                reply = stub.replies[index]
                self.send_response(reply.status)
                for k, v in reply.headers.items():
                    self.send_header(k, v)
                self.send_header("Content-Length", str(len(reply.body)))
                self.end_headers()
                self.wfile.write(reply.body)

            do_GET = _answer
            do_POST = _answer

            def log_message(self, *args: object) -> None:  # keep pytest output clean
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture()
def stub() -> Iterator[Stub]:
    s = Stub()
    try:
        yield s
    finally:
        s.close()


def problem_reply(
    status: int, slug: str, title: str, detail: str, retry_after: Optional[str] = None
) -> Reply:
    import json

    headers = {"Content-Type": "application/problem+json"}
    if retry_after is not None:
        headers["Retry-After"] = retry_after
    body = {
        "type": f"urn:reflectance:problem:{slug}",
        "title": title,
        "status": status,
        "detail": detail,
    }
    return Reply(status, json.dumps(body).encode(), headers)
