"""The W3C ``Server-Timing`` header, parsed into durations in milliseconds."""

from __future__ import annotations

from typing import Iterator, Mapping, Optional


def _split_outside_quotes(text: str, sep: str) -> list[str]:
    parts, current, quoted, escaped = [], [], False, False
    for ch in text:
        if escaped:
            current.append(ch)
            escaped = False
        elif ch == "\\" and quoted:
            current.append(ch)
            escaped = True
        elif ch == '"':
            quoted = not quoted
            current.append(ch)
        elif ch == sep and not quoted:
            parts.append("".join(current))
            current = []
        else:
            current.append(ch)
    parts.append("".join(current))
    return parts


class ServerTiming(Mapping[str, float]):
    """Metric name → duration in ms, e.g. ``{"eval": 2.41, "encode": 1.10}``.

    Metrics without a ``dur`` parameter are kept with a duration of 0.0; ``descriptions`` holds
    any ``desc`` parameters.
    """

    def __init__(
        self, durations: Mapping[str, float], descriptions: Optional[Mapping[str, str]] = None
    ):
        self._durations = dict(durations)
        self.descriptions = dict(descriptions or {})

    @classmethod
    def parse(cls, header: Optional[str]) -> "ServerTiming":
        """Parses ``name;dur=1.2;desc="..." , name2;dur=3`` (unknown parameters are ignored)."""
        durations: dict[str, float] = {}
        descriptions: dict[str, str] = {}
        for entry in _split_outside_quotes(header or "", ","):
            fields = [f.strip() for f in _split_outside_quotes(entry, ";")]
            name = fields[0] if fields else ""
            if not name:
                continue
            durations.setdefault(name, 0.0)
            for param in fields[1:]:
                key, _, value = param.partition("=")
                key, value = key.strip().lower(), value.strip()
                if len(value) >= 2 and value[0] == value[-1] == '"':
                    value = value[1:-1].replace('\\"', '"').replace("\\\\", "\\")
                if key == "dur":
                    try:
                        durations[name] = float(value)
                    except ValueError:
                        pass
                elif key == "desc":
                    descriptions[name] = value
        return cls(durations, descriptions)

    @property
    def eval_ms(self) -> Optional[float]:
        """The server's evaluation time in ms (``eval``), if reported."""
        return self._durations.get("eval")

    @property
    def encode_ms(self) -> Optional[float]:
        """The server's encoding time in ms (``encode``), if reported."""
        return self._durations.get("encode")

    def __getitem__(self, key: str) -> float:
        return self._durations[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._durations)

    def __len__(self) -> int:
        return len(self._durations)

    def __repr__(self) -> str:
        return f"ServerTiming({self._durations!r})"
