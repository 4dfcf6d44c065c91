"""Mission logs (MCAP) read back as numpy columns."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from os import PathLike
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _aps


@dataclass(frozen=True)
class Channel:
    """One channel of an MCAP log.

    Attributes:
        topic: e.g. ``"/aps/state"``.
        schema: the schema's name (``"aps.State"``, ``"foxglove.PoseInFrame"``, …).
        encoding: ``"json"`` (APS's own channels) or ``"protobuf"`` (Foxglove's).
        time: ``(T,)`` float64, each message's log time (s of mission time).
        columns: JSON channels: each field present in every message as an array — numbers
            ``(T,)`` float64, fixed-length lists of numbers ``(T, k)`` float64 — or, for other
            values (strings, lists of objects), a list of length T. Protobuf channels: ``{}``.
        messages: JSON channels: the messages as dicts; protobuf channels: ``None`` (open
            those in Foxglove).
    """

    topic: str
    schema: str
    encoding: str
    time: np.ndarray
    columns: Dict[str, Any]
    messages: Optional[List[Dict[str, Any]]]

    def __getitem__(self, field: str) -> Any:
        return self.columns[field]


def _columns(messages: List[Dict[str, Any]]) -> Dict[str, Any]:
    if not messages:
        return {}
    keys = [k for k in messages[0] if all(k in m for m in messages)]
    out: Dict[str, Any] = {}
    for k in keys:
        vals = [m[k] for m in messages]

        def number(v: Any) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool)

        if all(number(v) for v in vals):
            out[k] = np.asarray(vals, dtype=np.float64)
        elif all(isinstance(v, list) and all(number(x) for x in v) for v in vals) and len(
            {len(v) for v in vals}
        ) == 1 and vals[0]:
            out[k] = np.asarray(vals, dtype=np.float64).reshape(len(vals), -1)
        else:
            out[k] = vals
    return out


@dataclass(frozen=True)
class Log:
    """An APS MCAP log (``mission.mcap``) read into numpy (:func:`read_log`).

    Attributes:
        channels: topic → :class:`Channel` (``log["/aps/state"]["position"]`` is ``(T, 3)``).
        summary: the mission summary stored in the file (``summary.json``), if it got that far.
        metadata: the metadata records, name → key → value (``aps.config``: seed, field and
            settings; ``aps.summary``).
        attachments: name → bytes (``mission.toml``: the configuration the mission ran).
        truncated: ``None`` if the file was read to its end; else why it stopped early (a
            recorder killed mid-mission: the complete chunks before it are all here).
    """

    channels: Dict[str, Channel]
    summary: Optional[Dict[str, Any]]
    metadata: Dict[str, Dict[str, str]]
    attachments: Dict[str, bytes]
    truncated: Optional[str]

    def __getitem__(self, topic: str) -> Channel:
        try:
            return self.channels[topic]
        except KeyError:
            raise KeyError(
                f"no channel {topic!r} in the log; it has {sorted(self.channels)}"
            ) from None


def read_log(path: Union[str, PathLike]) -> Log:
    """Reads an MCAP log written by ``aps mission`` (or ``aps launch``'s recorder) into numpy
    arrays per channel.

    After ``aps mission --flowers 3 --seed 1 --out run``::

        log = aps.read_log("run/mission.mcap")
        log["/aps/state"]["position"]        # (T, 3) float64, at the log rate
        log["/aps/state"].time               # (T,) s
        log["/aps/events"]["kind"]           # ["take_off", "survey", …]
        log.summary["pollinated"]

    Raises:
        ApsIOError: the file cannot be read.
        InvalidInputError: it is not an MCAP file, or it is damaged (a record whose CRC or
            compression does not check: not a file cut short, which ``truncated`` reports).
    """
    metadata, attachments, channels, stopped = _aps.read_log_raw(os.fspath(path))
    out: Dict[str, Channel] = {}
    for topic, schema, encoding, times, text in channels:
        msgs = json.loads(text) if encoding == "json" else None
        out[topic] = Channel(
            topic=topic,
            schema=schema,
            encoding=encoding,
            time=np.asarray(times, dtype=np.float64) * 1e-9,
            columns=_columns(msgs) if msgs is not None else {},
            messages=msgs,
        )
    summary = None
    if "aps.summary" in metadata and "json" in metadata["aps.summary"]:
        summary = json.loads(metadata["aps.summary"]["json"])
    return Log(
        channels=out,
        summary=summary,
        metadata=metadata,
        attachments={name: bytes(data) for name, _media, data in attachments},
        truncated=stopped,
    )
