"""Highest setpoint rate the relay firmware sustains for 3 servos without underruns, against
the servo bus's own limit at 115200 baud.

The firmware runs in simavr (throttled to real time) with the Smart Servo emulator on its bus;
the host streams a synchronised PTP schedule cut into ever shorter slots through RelayBackend
(one frame in flight, the relay's flow control) and checks for underruns, that every PWM frame
reached the bus, and how evenly the slots were played.

Needs script/firmware to have built the firmware and the harness.
Run: python benchmarks/bench_relay.py
"""

from __future__ import annotations

import warnings

import numpy as np

import morolab as ml
import morolab.relay
from morolab.relay.simavr import SimulatedMega

BAUD_BITS = 10 / 115200  # s per byte, 8N1
PWM_FRAME, ACK_FRAME = 9, 6  # bytes: setPwmMove and the servo's acknowledgement
READ_REQUEST, ANGLE_REPLY = 7, 11


def bus_limit(servos: int = 3) -> tuple[float, float]:
    per_setpoint = servos * (PWM_FRAME + ACK_FRAME) * BAUD_BITS
    telemetry = servos * (READ_REQUEST + ANGLE_REPLY) * BAUD_BITS
    return per_setpoint, telemetry


def trial(slot_ms: float, telemetry_ms: int) -> dict:
    goal = (60.0, 40.0, 50.0)
    t1 = ml.t1_max((0, 0, 0), goal)
    slots = max(1, int(round(t1 * 1000 / slot_ms)))
    sched = ml.schedule(ml.ptp((0, 0, 0), goal), slots)
    with SimulatedMega() as mega:
        backend = mega.backend(telemetry_ms=telemetry_ms)
        try:
            rec = backend.run(sched, settle=0.2)
            notes = rec.notes
        except ml.relay.RelayError as err:  # the relay fell into FAULT after an underrun
            notes = (err.recording.notes if err.recording is not None else ()) + ("UNDERRUN",)
        frames = mega.bus.pwm_frames(with_times=True)
    underruns = [n for n in notes if n.startswith(("UNDERRUN", "TIMEOUT"))]
    ones = [t for t, dev, p in frames if dev == 1]
    spacing = np.diff(ones[:-1]) * 1000 if len(ones) > 2 else np.array([np.nan])
    return {
        "slot_ms": t1 * 1000 / slots,
        "slots": slots,
        "underruns": len(underruns),
        "frames": len(frames),
        "expected": 3 * (slots + 1) + 6,  # + PWM 0 at boot and at the stop before streaming
        "spacing_ms": float(np.median(spacing)),
        "late_ms": float(np.percentile(np.abs(spacing - t1 * 1000 / slots), 95)),
    }


def main() -> None:
    warnings.simplefilter("ignore")
    per_setpoint, telemetry = bus_limit()
    print(f"servo bus at 115200 baud: {PWM_FRAME}+{ACK_FRAME} bytes per servo per setpoint = "
          f"{per_setpoint * 1000:.2f} ms for 3 servos -> at most {1 / per_setpoint:.0f} setpoints/s; "
          f"angle reads for telemetry cost {telemetry * 1000:.2f} ms each")
    for telemetry_ms in (20, 0):
        print(f"\ntelemetry {'every %d ms' % telemetry_ms if telemetry_ms else 'off'}:")
        print(f"{'slot ms':>8} {'rate /s':>8} {'underruns':>10} {'PWM frames':>12} {'median gap ms':>14} {'p95 |gap - slot| ms':>20}")
        best = None
        for slot_ms in (50, 20, 10, 8, 6, 5, 4):
            r = trial(slot_ms, telemetry_ms)
            ok = r["underruns"] == 0 and r["frames"] >= r["expected"]
            print(f"{r['slot_ms']:8.2f} {1000 / r['slot_ms']:8.0f} {r['underruns']:10d} {r['frames']:>6}/{r['expected']:<5} "
                  f"{r['spacing_ms']:14.2f} {r['late_ms']:20.2f}{'' if ok else '   <- not sustained'}")
            if ok:
                best = r
        if best:
            print(f"highest sustained: {1000 / best['slot_ms']:.0f} setpoints/s ({best['slot_ms']:.2f} ms slots); "
                  f"the bus allows {1 / per_setpoint:.0f}/s for PWM frames alone")

if __name__ == "__main__":
    main()
