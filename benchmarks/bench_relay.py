"""How many setpoints per second the relay takes and plays for 3 servos, against the servo
bus's own limit at 115200 baud, and how evenly the servos share the bus.

The firmware runs in simavr with emulated Smart Servos on its bus; every figure is measured in
simulated time from the harness's log (bus frames and host lines stamped by the simulated
clock), so a busy machine does not change them.

1. The host link: setpoints per second the relay accepts while the host fills its buffer, with
   one frame in flight (protocol 1) and with the window of frames counted against the relay's
   128-byte receive buffer (protocol 2).
2. Playback: a synchronised PTP cut into ever shorter slots, streamed by RelayBackend.run: the
   rate played, the frames each servo received, and faults.

3. With ``--soak SECONDS``: a long stream of 10 ms setpoints, counting what each servo received
   and every FAULT or WARN (a servo emulation too slow for the bus would show false SERVO ones).

Needs script/firmware to have built the firmware and the harness.
Run: python benchmarks/bench_relay.py [--soak 180]
"""

from __future__ import annotations

import warnings

import numpy as np

import morolab as ml
import morolab.relay
from morolab.relay.simavr import SimulatedMega

BYTE_S = 10 / 115200  # s per byte, 8N1
PWM_FRAME, ACK_FRAME = 9, 6  # bytes: setPwmMove and the servo's acknowledgement
READ_REQUEST, ANGLE_REPLY = 7, 11


def bus_limit(servos: int = 3, poll_ms: float = 20.0) -> tuple[float, float]:
    """Setpoints/s the bus carries by its bytes alone: without and with the 20 ms angle reads."""
    per_setpoint = servos * (PWM_FRAME + ACK_FRAME) * BYTE_S
    reads = servos * (READ_REQUEST + ANGLE_REPLY) * BYTE_S / (poll_ms / 1000)
    return 1 / per_setpoint, (1 - reads) / per_setpoint


def link_rate(window: int | None, seconds: float = 1.5) -> float:
    """Setpoints/s the relay accepts (OK SP in simulated time) while the host fills its buffer
    before GO, where nothing but the link limits the rate."""
    with SimulatedMega() as mega:
        backend = mega.backend(telemetry_ms=0)
        backend.window_bytes = window
        rows = [(1, [0, 0, 0])] * int(seconds * 1000)
        backend.stop()
        backend.reset(None)
        try:
            backend.play_setpoints(rows, timeout=30)  # the streaming half of run()
        except ml.relay.RelayError:
            pass  # an underrun: the host could not keep up with 1 ms setpoints, as expected
        oks = [t for t, text in mega.bus.host_lines() if text.startswith("OK SP")]
    t = np.array(oks[:27])  # filling the buffer before GO: only the link limits the rate
    return (len(t) - 1) / (t[-1] - t[0])


def playback(slot_ms: float, telemetry_ms: int) -> dict:
    goal = (60.0, 40.0, 50.0)
    t1 = ml.t1_max((0, 0, 0), goal)
    slots = max(1, int(round(t1 * 1000 / slot_ms)))
    sched = ml.schedule(ml.ptp((0, 0, 0), goal), slots)
    fault = ""
    with SimulatedMega() as mega:
        backend = mega.backend(telemetry_ms=telemetry_ms)
        try:
            backend.run(sched, settle=0.1)
        except ml.relay.RelayError as err:
            fault = str(err.reply) if err.reply is not None else str(err)[:40]
            if err.code is ml.relay.Code.FAULT_TIMEOUT:  # how long was this process silent?
                heard = np.array(mega.bus.host_bytes())
                fault += f" (host silent {1000 * np.diff(heard).max():.0f} ms)" if len(heard) > 1 else ""
        frames = mega.bus.pwm_frames(with_times=True)
    playing = [f for f in frames if f[2] != 0 or f[0] > frames[0][0] + 0.05]
    per_servo = [sum(1 for _, dev, _ in playing if dev == j) for j in (1, 2, 3)]
    ones = np.array([t for t, dev, _ in playing if dev == 1])
    span = ones[-1] - ones[0] if len(ones) > 1 else np.nan
    return {"slot_ms": t1 * 1000 / slots, "slots": slots, "per_servo": per_servo,
            "rate": (per_servo[0] - 1) / span if span else np.nan, "fault": fault}


def soak(seconds: float, slot_ms: int = 10) -> None:
    """Stream ``seconds`` of ``slot_ms`` setpoints (small PWMs, signs flipping every 0.4 s)."""
    flip = int(400 / slot_ms)
    rows = [(slot_ms, [s * 15, -s * 15, s * 15]) for s in np.repeat([1, -1], flip).tolist() * int(seconds * 1000 / (2 * 400))]
    with SimulatedMega() as mega:
        backend = mega.backend()
        backend.stop()
        backend.reset(None)
        fault = "-"
        try:
            backend.play_setpoints(rows, timeout=seconds * 2 + 10)
        except ml.relay.RelayError as err:
            fault = str(err.reply) if err.reply is not None else str(err)[:60]
        lines = [text for _, text in mega.bus.host_lines() if text.startswith(("FAULT", "WARN"))]
        frames = mega.bus.pwm_frames()
    per_servo = [sum(1 for dev, p in frames if dev == j and p) for j in (1, 2, 3)]
    print(f"\nsoak: {len(rows)} setpoints of {slot_ms} ms ({len(rows) * slot_ms / 1000:.0f} s): servos 1/2/3 received "
          f"{per_servo[0]}/{per_servo[1]}/{per_servo[2]}; FAULT/WARN frames: {lines or 'none'}; run: {fault}")


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description="setpoint rates through the relay firmware in simavr")
    parser.add_argument("--soak", type=float, default=0.0, help="also stream this many seconds of 10 ms setpoints")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    bare, with_reads = bus_limit()
    print(f"servo bus at 115200 baud: {PWM_FRAME}+{ACK_FRAME} bytes per servo per setpoint -> at most "
          f"{bare:.0f} setpoints/s for 3 servos by bytes alone, {with_reads:.0f}/s beside the angle reads "
          "every 20 ms (the emulated servos answer 150 µs after a frame; the firmware adds its loop)")

    print("\nhost link, filling the relay's buffer:")
    one = link_rate(1)
    many = link_rate(None)
    print(f"  one frame in flight (protocol 1): {one:6.0f} setpoints/s accepted")
    print(f"  window of 128 bytes (protocol 2): {many:6.0f} setpoints/s accepted ({many / one:.1f}x)")

    for telemetry_ms in (20, 0):
        print(f"\nplayback, telemetry {'every %d ms' % telemetry_ms if telemetry_ms else 'off'}:")
        print(f"{'slot ms':>8} {'wanted /s':>10} {'played /s':>10} {'frames servo 1/2/3':>22} {'fault':>16}")
        for slot_ms in (20, 10, 8, 6, 5, 4):
            r = playback(slot_ms, telemetry_ms)
            frames = "/".join(str(n) for n in r["per_servo"])
            print(f"{r['slot_ms']:8.2f} {1000 / r['slot_ms']:10.0f} {r['rate']:10.0f} "
                  f"{frames + ' of ' + str(r['slots'] + 1):>22} {r['fault'] or '-':>16}")

    if args.soak > 0:
        soak(args.soak)
    print("\n(a FAULT TIMEOUT above means this Python process went unscheduled for the watchdog's "
          "100 ms on a loaded machine: the relay stopped the robot, as it should)")


if __name__ == "__main__":
    main()
