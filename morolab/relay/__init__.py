"""The path to a real morobot: the relay firmware's host protocol and the pyserial client.

See ``arduino/PROTOCOL.md`` for the wire format and ``arduino/morolab_relay`` for the firmware.
"""

from .client import HEARTBEAT_S, MEGA_USB_IDS, RelayBackend, RelayError, find_port
from .protocol import Code, crc8, decode, encode

__all__ = ["RelayBackend", "RelayError", "Code", "find_port", "MEGA_USB_IDS", "HEARTBEAT_S", "crc8", "encode", "decode"]
