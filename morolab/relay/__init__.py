"""The path to a real morobot: the relay firmware's host protocol and the pyserial client.

See ``arduino/PROTOCOL.md`` for the wire format and ``arduino/morolab_relay`` for the firmware.
"""

from .client import MEGA_USB_IDS, RelayBackend, RelayError, find_port
from .protocol import crc8, decode, encode

__all__ = ["RelayBackend", "RelayError", "find_port", "MEGA_USB_IDS", "crc8", "encode", "decode"]
