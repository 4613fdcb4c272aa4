"""When and how long to wait before repeating a request the server shed (503)."""

from __future__ import annotations

import random
from dataclasses import dataclass
from datetime import datetime, timezone
from email.utils import parsedate_to_datetime
from typing import Optional


def retry_after_seconds(value: Optional[str], now: Optional[datetime] = None) -> Optional[float]:
    """Parses a ``Retry-After`` header (RFC 9110 §10.2.3): delta-seconds or an HTTP-date.

    Returns the seconds to wait (never negative), or None when absent or unreadable.
    """
    if value is None:
        return None
    value = value.strip()
    if value.isdigit():
        return float(value)
    try:
        when = parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=timezone.utc)
    now = now or datetime.now(timezone.utc)
    return max(0.0, (when - now).total_seconds())


@dataclass(frozen=True)
class RetryPolicy:
    """Bounded exponential backoff that honours ``Retry-After``.

    Attempt k (0-based) of a 503 answer waits ``max(retry_after, backoff * 2**k)``, the backoff
    part stretched by up to ``jitter`` (a fraction, upwards only, so the server's wish stays a
    lower bound) to spread clients that were shed together. After ``retries`` repeats, or when
    the wait would exceed ``max_wait`` seconds, the 503 is raised.
    """

    retries: int = 3
    backoff: float = 0.5
    max_wait: float = 30.0
    jitter: float = 0.25

    def wait(self, attempt: int, retry_after: Optional[float]) -> Optional[float]:
        """Seconds to sleep before repeat number ``attempt + 1``, or None to give up."""
        if attempt >= self.retries:
            return None
        backoff = self.backoff * (2.0**attempt) * (1.0 + self.jitter * random.random())
        wait = max(retry_after or 0.0, backoff)
        if wait > self.max_wait:
            return None
        return wait
