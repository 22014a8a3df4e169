"""JSON for server frames: compact, always valid JSON (no NaN), numpy values accepted; and
``json_safe``, the one place where a NaN becomes a JSON ``null`` (``state``, the replay output,
the benchmark reports).

A ``state`` is the Runtime's typed snapshot (``mtrc.touch.server_messages.StateSnapshot``),
encoded once per broadcast and completed per client with its ``role``, ``ack_t`` and
``recording`` (``StateFrame``), so that many clients cost one encoding.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from mtrc.touch.server_messages import StateSnapshot


def _default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple | set | frozenset):
        return list(value)
    raise TypeError(f"cannot encode {type(value).__name__} as JSON")


def json_safe(value: Any) -> Any:
    """``value`` for JSON: every non-finite float (NaN: not known yet) replaced by None, numpy
    arrays and scalars as lists and floats, tuples as lists."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, Mapping):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def dumps(obj: Any) -> str:
    """Compact JSON text; NaN and infinities become ``null``."""
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False, default=_default)
    except ValueError:
        return json.dumps(json_safe(obj), separators=(",", ":"), allow_nan=False, default=_default)


class StateFrame:
    """One ``state`` message, encoded once, completed per client.

    Args:
        snapshot: the Runtime's ``snapshot()`` (every field but ``role``, ``ack_t`` and
            ``recording``), kept as ``snapshot`` for the 3D view.
    """

    def __init__(self, snapshot: StateSnapshot) -> None:
        self.snapshot = snapshot
        # the JSON mode gives null for NaN and lists for tuples; ``dumps`` writes Python's
        # float repr, as every other server frame
        self._head = dumps(snapshot.model_dump(mode="json"))[:-1]

    def for_client(
        self, role: str, ack_t: float | None, recording: Mapping[str, Any] | None = None
    ) -> str:
        """The frame for a client with ``role`` whose last heartbeat had ``t`` = ``ack_t`` [ms],
        with its session's ``recording`` (``{on, detail}``) when given."""
        ack = "null" if ack_t is None or not math.isfinite(ack_t) else repr(float(ack_t))
        tail = "" if recording is None else f',"recording":{dumps(recording)}'
        return f'{self._head},"role":"{role}","ack_t":{ack}{tail}}}'
