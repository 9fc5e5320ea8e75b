"""Where the relay is: the USB ids of Arduino Mega boards, finding the board's serial port, opening
it with errors a student can act on, and the guard that keeps the test suite off real hardware.

>>> (0x2341, 0x0042) in MEGA_USB_IDS
True
"""

from __future__ import annotations

import os

from .serial_link import RelayError

__all__ = ["MEGA_USB_IDS", "find_port", "open_port", "no_hardware_under_test"]

#: USB (vendor, product) ids of Arduino Mega 2560 boards and the usual clones' USB chips.
MEGA_USB_IDS = {
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2341, 0x0042): "Arduino Mega 2560 R3",
    (0x2A03, 0x0010): "Arduino Mega 2560 (arduino.org)",
    (0x2A03, 0x0042): "Arduino Mega 2560 R3 (arduino.org)",
    (0x1A86, 0x7523): "CH340 USB serial (Mega clone)",
    (0x0403, 0x6001): "FTDI USB serial (Mega clone)",
}


def no_hardware_under_test() -> None:
    """Refuse a real board while the test suite runs (``MOROLAB_TEST`` is set)."""
    if os.environ.get("MOROLAB_TEST"):
        raise RelayError(
            "a real robot is off limits while the test suite runs (MOROLAB_TEST is set): "
            "unset MOROLAB_TEST to use the board."
        )


def find_port() -> str:
    """The serial port of the first connected Arduino Mega (by its USB ids)."""
    from serial.tools import list_ports

    no_hardware_under_test()

    seen = []
    for info in list_ports.comports():
        seen.append(info.device)
        if (info.vid, info.pid) in MEGA_USB_IDS:
            return info.device
    where = ", ".join(seen) if seen else "no serial ports at all"
    raise RelayError(
        f"no Arduino Mega found (looked at: {where}). Connect the board by USB, or name its port: "
        "RelayBackend('/dev/ttyACM0') / --backend serial:/dev/ttyACM0."
    )


def open_port(port: str, baudrate: int):
    """The pyserial port ``port``, opened for the relay; a RelayError saying what to do otherwise."""
    import serial

    try:
        return serial.Serial(port, baudrate, timeout=0.02, write_timeout=1.0)
    except (serial.SerialException, OSError) as err:
        text = str(err)
        if isinstance(err, PermissionError) or "Permission denied" in text or "Errno 13" in text:
            raise RelayError(
                f"permission denied on {port}: add yourself to the dialout group "
                "(sudo usermod -aG dialout $USER, then log in again)."
            ) from None
        raise RelayError(f"cannot open {port}: {text}. Is the board connected?") from None
