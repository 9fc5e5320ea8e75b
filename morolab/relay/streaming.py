"""Streams into the relay's buffers: a Schedule as timed setpoints (``SP``, ``GO``, ``END``), and an
on-board plan's segments (``CO``, ``SEG``), refilled while the relay tracks. Frames go out in a
window counted against the relay's receive buffer, and no faster than the relay's ``free`` room
allows (``arduino/PROTOCOL.md`` "Flow control").

A setpoint holds at most 1000 ms, so a longer slot (a slow move cut into few slots) goes out as
several setpoints of the same PWMs that add up to it: every schedule the simulator plays also plays
on the relay.

>>> setpoint_ms(2500)
[834, 833, 833]
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import protocol as proto
from .serial_link import HEARTBEAT_S, RelayError, RelayLink, Window

__all__ = ["setpoint_ms", "setpoint_rows", "schedule_frames", "segment_groups", "stream", "MAX_SETPOINT_MS"]

#: The longest setpoint the relay takes, ms (PROTOCOL.md SP).
MAX_SETPOINT_MS = 1000
#: GO once this many ms are buffered (or the buffer is nearly full, or the rows end): a host that
#: stalls briefly then never lets the buffer run dry.
GO_AFTER_MS = 200


def setpoint_ms(ms: int) -> list[int]:
    """A hold of ``ms`` ms as setpoints of at most MAX_SETPOINT_MS, as even as whole ms allow."""
    parts = max(1, math.ceil(ms / MAX_SETPOINT_MS))
    base, extra = divmod(int(ms), parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


def setpoint_rows(schedule) -> list[tuple[int, list[int]]]:
    """(ms, PWMs) per setpoint of ``schedule``: each slot's length in whole ms on the board's clock,
    a slot longer than a setpoint holds split into several."""
    edges = np.round(np.append(schedule.t, schedule.duration) * 1000).astype(int)
    rows = []
    for a, b, row in zip(edges[:-1], edges[1:], schedule.pwm):
        if b > a:
            pwm = [int(x) for x in row]
            rows += [(ms, pwm) for ms in setpoint_ms(int(b - a))]
    return rows


def schedule_frames(rows, first_seq: int, final_stop: bool) -> list[tuple[str, bytes, int]]:
    """The frames that play ``rows`` (what, frame, slots it takes): the setpoints numbered from
    ``first_seq`` with GO among them, and END."""
    frames: list[tuple[str, bytes, int]] = []
    capacity = 32 - 4  # GO before the buffer is full, so a host that falls behind cannot stall it
    buffered = np.cumsum([ms for ms, _ in rows])
    go_at = min(len(rows) - 1, capacity - 1, int(np.searchsorted(buffered, GO_AFTER_MS))) if rows else -1
    for i, (ms, pwm) in enumerate(rows):
        frames.append(("SP", proto.encode(f"SP {(first_seq + i) % 65536} {ms} " + " ".join(map(str, pwm))), 1))
        if i == go_at:
            frames.append(("GO", proto.encode("GO"), 0))
    if not rows:
        frames.append(("GO", proto.encode("GO"), 0))
    if final_stop:
        frames.append(("END", proto.encode("END"), 0))
    return frames


def segment_groups(bodies: list[str]) -> list[list[tuple[str, bytes, int]]]:
    """A plan's CO and SEG bodies as one group of frames per segment, the first of each taking the
    segment's slot in the relay's buffer."""
    groups, group = [], []
    for body in bodies:
        what = body.split()[0]
        group.append((what, proto.encode(body), 0 if group else 1))
        if what == "SEG":
            groups.append(group)
            group = []
    return groups


def stream(link: RelayLink, frames, window_size: int, deadline: float, limit: float, during: str,
           on_reply=None, taking: str = "schedule", free: int | None = None) -> int | None:
    """Send ``frames`` (what, frame, slots) with a window of frames in flight: no more bytes than
    ``window_size`` unanswered, and no frame that takes a slot while the relay's last ``free``
    (its answer to SP or SEG, or its status; ``free`` if known before) has none left.
    ``on_reply(what, reply)`` sees each OK. An ERR stops every servo and raises; so does
    ``deadline`` (after ``limit`` s), saying the relay did not take ``taking``; ``during`` names
    the call in a fault's message. Returns the relay's last ``free``."""
    window = Window(window_size)
    state = {"free": free, "slots": 0}  # the relay's free room, slots taken by frames in flight
    sent = 0
    while sent < len(frames) or len(window):
        link.raise_fault(during)
        if time.monotonic() >= deadline:
            link.realtime_stop()
            raise RelayError(f"the relay did not take the {taking} within {limit:g} s (its buffer stayed full): "
                             "morolab stopped every servo. Is the relay still playing?", link.partial())
        progressed = False
        while sent < len(frames) and _may_send(frames[sent], window, state):
            what, frame, slots = frames[sent]
            link.write(frame)
            window.sent(what, len(frame))
            state["slots"] += slots
            sent += 1
            progressed = True
        if not progressed:
            link.keep_alive()  # the buffer is full: keep the watchdog fed while it drains
        for reply in link.replies(0.002 if progressed else HEARTBEAT_S):
            _answered(link, window, state, reply, on_reply)
        status = link.status
        if state["free"] is not None and state["free"] <= 0 and status is not None and state["slots"] == 0:
            state["free"] = status.free
            link.status = None
    return state["free"]


def _may_send(item, window: Window, state: dict) -> bool:
    _, frame, slots = item
    if not window.fits(len(frame)):
        return False
    if slots and state["free"] is None:
        return state["slots"] == 0  # the first reply tells how much room there is
    return not slots or state["free"] - state["slots"] > 0


def _answered(link: RelayLink, window: Window, state: dict, reply: proto.Reply, on_reply) -> None:
    if not len(window):
        link.events.append(f"unexpected {str(reply)!r}")
        return
    what = window.answered()
    if reply.kind == "ERR":
        link.realtime_stop()
        raise RelayError(link.explain(reply, what) + " morolab stopped every servo.", link.partial(), reply)
    if what in ("SP", "SEG"):
        words = reply.words
        state["free"] = int(words[2]) if len(words) > 2 and words[2].isdigit() else 0
        state["slots"] -= 1
        link.status = None  # a status sent before this reply is older than it
    if on_reply is not None:
        on_reply(what, reply)
