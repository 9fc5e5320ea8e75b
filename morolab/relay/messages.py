"""The sentences that explain what the relay said: an ``ERR`` reply to a command, a ``FAULT`` it
latched, a handshake that went wrong. Each names what happened and what to do.

>>> from morolab.relay import protocol as proto
>>> explain(proto.decode(proto.encode("FAULT LATE 2 -1160")), "track", [(-100, 100)] * 3)[:75]
'FAULT LATE 2: the on-board move did not finish in time; joint 2 was -11.60°'
"""

from __future__ import annotations

from . import protocol as proto
from .protocol import Code

__all__ = ["explain", "who_answered", "KNOWN_BANNERS"]

#: Other firmware a Mega (or a board on its port) may answer with, by a word of its banner.
KNOWN_BANNERS = {"grbl": "GRBL", "marlin": "Marlin", "klipper": "Klipper", "firmata": "Firmata",
                 "repetier": "Repetier", "smoothie": "Smoothieware"}

_BUSY_ADVICE = {
    "PLAY": "a schedule is playing: wait for it, or stop it with backend.stop()",
    "MOVE": "a MOVE is under way: wait for it (backend.wait), or stop it with backend.stop()",
    "TRACK": "an on-board move is under way: wait for it, or stop it with backend.stop()",
    "FAULT": "a fault is latched (every servo got PWM 0): backend.stop() clears it once you know why",
}


def who_answered(text: str) -> str:
    """What answered the handshake with ``text``, in words (another firmware, or an unknown one)."""
    who = next((name for key, name in KNOWN_BANNERS.items() if key in text.lower()), None)
    return f"that is {who}, not the morolab relay" if who else "that is not the morolab relay's handshake"


def _limits_of(limits, j: int | None) -> str:
    if j is None or not 1 <= j <= len(limits):
        return "its limits"
    lo, hi = limits[j - 1]
    return f"its limits [{lo}, {hi}]°"


def _refusal(reply: proto.Reply, what: str, limits) -> str | None:
    """The sentence for an ERR reply the client explains itself, or None."""
    code, j = reply.code, reply.joint
    if code is Code.ERR_LIMIT:
        if what == "RUN":
            return (f"the relay refused RUN: joint {j} stands outside {_limits_of(limits, j)} or more than 5° from "
                    "where the plan starts it (checked on the relay): move it to the plan's start first.")
        where = "a segment of the plan leaves" if what == "SEG" else "target is outside"
        also = " (or the joint stands outside them, or away from the plan's start)" if what == "SEG" else ""
        return (f"the relay refused {what}: joint {j}'s {where} {_limits_of(limits, j)}{also} "
                "(checked on the relay): choose a target inside them.")
    if code is Code.ERR_BUSY:
        state = reply.words[1] if len(reply.words) > 1 else "?"
        advice = _BUSY_ADVICE.get(state, "stop it with backend.stop()")
        return f"the relay refused {what}: it is in state {state}; {advice}."
    if code is Code.ERR_FULL:
        return f"the relay refused {what}: its buffer is full (the host ran ahead of the flow control)."
    return None


#: Per fault: what happened (with {j}, the joint, and {limits}, its limits), and what to do.
_FAULTS = {
    Code.FAULT_LIMIT: ("joint {j} would have stopped past {limits} at its speed (checked before motion)",
                       "Plan the move inside the limits, or slower near them; backend.stop() clears the fault."),
    Code.FAULT_SERVO: ("servo {j} stopped answering on the bus while the robot moved",
                       "Check its cable and power; backend.stop() clears the fault."),
    Code.FAULT_UNDERRUN: ("the relay's setpoint buffer ran dry before the end of the schedule, or a plan's segments "
                          "ran out before its last one (the host fell behind)",
                          "Use longer slots, or a less busy computer."),
    Code.FAULT_TIMEOUT: ("the host sent nothing for the relay's watchdog period while the robot played",
                         "A held PWM needs the host to keep talking (backend.wait keeps it alive); backend.stop() "
                         "clears the fault."),
    Code.FAULT_FOLLOW: ("joint {j} did not move as its motor model said it would, for longer than a readout's noise "
                        "explains (a blocked joint, a readout that sticks, a servo that re-zeroed, or a motor model "
                        "from another servo)",
                        "Free the joint or check the servo; backend.stop() clears the fault."),
    Code.FAULT_JUMP: ("servo {j}'s reading jumped further than a servo can turn (a servo that browned out and "
                      "re-zeroed, or a garbled reply)",
                      "Its zero may have moved, so the limits mean nothing until you have looked: check the servo "
                      "and its angle, then open a new RelayBackend (its handshake clears the fault)."),
    Code.FAULT_LATE: ("the on-board move did not finish in time; joint {j} was {error:+.2f}° from its goal (a "
                      "timed-out move is no arrival)",
                      "The motor model may be far from the servo: calibrate (ml.OnBoardLoop(calibrate=True)); "
                      "backend.stop() clears the fault."),
    Code.FAULT_SHORT: ("the on-board move came to rest with joint {j} {error:+.2f}° from its goal, its top-ups spent "
                       "(a move at rest off its goal is no arrival)",
                       "The motor model may be far from the servo (calibrate: ml.OnBoardLoop(calibrate=True)), or its "
                       "readout stuck; backend.stop() clears the fault."),
}


def _fault(reply: proto.Reply, limits) -> str | None:
    """The sentence for a FAULT frame, or None."""
    if reply.code not in _FAULTS:
        return None
    happened, todo = _FAULTS[reply.code]
    j = reply.joint
    error = reply.ints[1] / 100.0 if len(reply.ints) > 1 else float("nan")
    name = " ".join((reply.kind,) + reply.words[:2 if j is not None else 1])
    happened = happened.format(j=j, limits=_limits_of(limits, j), error=error)
    return f"{name}: {happened}, so the relay stopped every servo. {todo}"


def explain(reply: proto.Reply, what: str, limits) -> str:
    """A sentence for an ERR reply to the command ``what``, or a FAULT frame, naming what to do;
    ``limits`` are the joints' (low, high) rows, whole degrees."""
    code = reply.code
    if code is None:
        return (f"the relay answered {what} with {str(reply)!r}, which this morolab does not know: is the firmware "
                "from this morolab?")
    text = _refusal(reply, what, limits) if code.kind == "ERR" else _fault(reply, limits)
    return text if text is not None else f"the relay refused {what}: {str(reply)} ({code.meaning})."
