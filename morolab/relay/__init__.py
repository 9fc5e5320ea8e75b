"""The path to a real morobot: the relay firmware's host protocol and the pyserial client.

See ``arduino/PROTOCOL.md`` for the wire format and ``arduino/morolab_relay`` for the firmware.
One concern per module: ``protocol`` (frames and codes), ``link`` (the framed serial link),
``ports`` (finding the board), ``messages`` (what the relay's replies mean), ``streaming``
(schedules and plans into the relay's buffers), ``relay_backend`` (RelayBackend), ``simavr`` (the
firmware in simavr).
"""

from .serial_link import HEARTBEAT_S, RelayError
from .ports import MEGA_USB_IDS, find_port
from .protocol import Code, crc8, decode, encode
from .relay_backend import RelayBackend

__all__ = ["RelayBackend", "RelayError", "Code", "find_port", "MEGA_USB_IDS", "HEARTBEAT_S", "crc8", "encode", "decode"]
