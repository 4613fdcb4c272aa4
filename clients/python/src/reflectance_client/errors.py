"""The one exception type of the client: an RFC 9457 problem answered by the server."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import httpx

# Problem types the client itself raises when an answer breaks the contract (not the server's).
UNEXPECTED_RESPONSE = "urn:reflectance-client:unexpected-response"


@dataclass(frozen=True)
class FieldIssue:
    """One entry of a problem's `errors`: which field of the request (a JSON Pointer) and why."""

    pointer: str
    detail: str


class ReflectanceError(Exception):
    """A refused or failed request, with the members of the server's problem body.

    Attributes:
        type: the problem type URI, e.g. ``urn:reflectance:problem:validation``.
        title: a short summary of the problem type.
        status: the HTTP status code.
        detail: what went wrong with this request.
        errors: the fields at fault (validation problems), each a :class:`FieldIssue`.
        retry_after: seconds the server asked the client to wait (503), if it said.
        request_id: the server's ``X-Request-Id`` for this request, if any.
        body: the problem body as parsed (empty when the answer had none).
    """

    def __init__(
        self,
        type: str,
        title: str,
        status: int,
        detail: str,
        errors: Sequence[FieldIssue] = (),
        retry_after: Optional[float] = None,
        request_id: Optional[str] = None,
        body: Optional[Mapping[str, Any]] = None,
    ) -> None:
        self.type = type
        self.title = title
        self.status = status
        self.detail = detail
        self.errors = list(errors)
        self.retry_after = retry_after
        self.request_id = request_id
        self.body = dict(body or {})
        super().__init__(str(self))

    @property
    def pointers(self) -> list[str]:
        """The JSON Pointers of :attr:`errors`, in order."""
        return [e.pointer for e in self.errors]

    @property
    def slug(self) -> str:
        """The last segment of :attr:`type` (``validation``, ``overloaded``, ...)."""
        return self.type.rsplit(":", 1)[-1]

    def __str__(self) -> str:
        text = f"{self.status} {self.title}: {self.detail}"
        if self.errors:
            text += " [" + "; ".join(f"{e.pointer}: {e.detail}" for e in self.errors) + "]"
        return text

    def __repr__(self) -> str:
        return (
            f"ReflectanceError(type={self.type!r}, status={self.status}, "
            f"detail={self.detail!r}, pointers={self.pointers!r})"
        )

    @classmethod
    def from_response(cls, response: httpx.Response) -> "ReflectanceError":
        """Builds the error from an error answer, problem body or not."""
        from .retry import retry_after_seconds  # one parser of Retry-After

        body: dict[str, Any] = {}
        try:
            parsed = json.loads(response.content)
            if isinstance(parsed, dict):
                body = parsed
        except ValueError:
            pass
        raw_errors = body.get("errors")
        issues = [
            FieldIssue(str(e.get("pointer", "")), str(e.get("detail", "")))
            for e in (raw_errors if isinstance(raw_errors, list) else [])
            if isinstance(e, dict)
        ]
        status = body.get("status")
        return cls(
            type=str(body.get("type", "about:blank")),
            title=str(body.get("title", response.reason_phrase or "HTTP error")),
            status=status if isinstance(status, int) else response.status_code,
            detail=str(body.get("detail", response.text[:500])),
            errors=issues,
            retry_after=retry_after_seconds(response.headers.get("retry-after")),
            request_id=response.headers.get("x-request-id"),
            body=body,
        )

    @classmethod
    def unexpected(cls, response: httpx.Response, detail: str) -> "ReflectanceError":
        """An answer that does not follow the contract (wrong media type, shape mismatch)."""
        return cls(
            type=UNEXPECTED_RESPONSE,
            title="Unexpected response",
            status=response.status_code,
            detail=detail,
            request_id=response.headers.get("x-request-id"),
        )
