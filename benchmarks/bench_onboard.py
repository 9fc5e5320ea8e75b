"""On-board tracking: the relay firmware closing the loop itself, in simavr, against the same
algorithm run from Python and against the host-side particle-filter controller.

For every servo set (motor seeds, and perturbed sets with every dynamics parameter within ±25 %
of the defaults; see bench_control.py) and every move (bench_control's 8 PTP moves and 5 lines),
one row per implementation, all on servos with the same parameters:

- ``on board``: ``ml.OnBoardLoop`` on a RelayBackend: the firmware (build/firmware, in simavr
  with the emulated servo bus) gets the motor models and segment coefficients and tracks at
  10 ms from its own bus readings; scored on the emulated servos' true angles;
- ``host via relay``: the same algorithm in Python (``OnBoardLoop(where="host")``) driving the
  same firmware through its USB link (PWM and telemetry), at the host's pace;
- ``mirror on sim``: the same algorithm in Python on the in-process simulator;
- ``ClosedLoop on sim``: the host-side particle-filter controller (bench_control's "closed
  loop"), and for the ratios the cubic plan open loop and min-velocity stepping on the simulator.

A set marked calibrated learns its motor models once by ClosedLoop's self-calibration through
the relay (about 4 s); the others use the nominal model. Then the check the issue asks for: the
on-board figures within 2x of the host-side controller's figures (HOST_FIGURES, measured by
bench_control.py over 10 seeds and 20 perturbed sets), and the agreement of the on-board and the
host-side runs on each move within AGREEMENT_MM.

The PTP moves are the paper's cubic, or ``--profile``'s (a trapezoid or an S-curve goes to the
relay as several segments, cut where a joint's piece begins); the open-loop baseline stays the
cubic.

``--readout`` names one of bench_control.READOUT_SETS: the emulated servo bus and the simulator then
both read so (default ideal, the readout HOST_FIGURES were measured on), and the goals are 2x the
same run's ClosedLoop on sim.

Run: python benchmarks/bench_onboard.py [--seeds 3] [--perturbed 3] [--profile cubic] [--readout ideal]   (needs script/firmware)
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import morolab as ml
from morolab.control.onboard_loop import OnBoardLoop
from morolab.relay.protocol import Code
from morolab.relay.simavr import SimulatedMega

import bench_control

#: The host-side controller's figures (ml.ClosedLoop on the simulator, bench_control.py, 10 motor
#: seeds and 20 perturbed sets, 1410 runs): the issue asks for the on-board ones within 2x.
HOST_FIGURES = {
    "PTP final TCP error, median (mm)": 0.15,
    "PTP final TCP error, worst (mm)": 0.77,
    "PTP peak jerk / open-loop cubic's, worst": 0.54,
    "line max deviation, worst (mm)": 0.91,
    "line final TCP error, median (mm)": 0.21,
    "line RMS jerk / stepping's, median": 0.38,
    "line duration / stepping's, median": 0.70,
}
#: The stated tolerance between the two implementations in the harness: on each move the on-board
#: final TCP error lies within this of the host-side run's (mm), or below the PTP goal of 0.3 mm.
AGREEMENT_MM = 1.0


#: Runs started again because the host went quiet for the relay's watchdog period (the relay
#: stopped the robot, as it must): on a busy machine the host process can stall for 100 ms.
RETRIES = []


def _run_on_mega(servos, start, go, attempts: int = 3, readout_model=None):
    """``go(backend)`` on a fresh simulated Mega whose servos stand at ``start`` and read as
    ``readout_model`` says (default ideally); the true Recording."""
    for attempt in range(attempts):
        with SimulatedMega(start=start, servos=servos, readout_model=readout_model) as mega:
            backend = mega.backend(telemetry_ms=10)
            try:
                recording = go(backend)
            except ml.relay.RelayError as err:
                if err.code is not Code.FAULT_TIMEOUT or attempt == attempts - 1:
                    raise
                RETRIES.append(str(err).split(":")[0])
                continue
            truth = mega.true_recording(recording, since=("OK RUN", "STOPPED"))
            ticks = [e[2] for e in backend.estimates]
            return truth, ticks


def _calibrated_models(servos, start, readout_model=None):
    """Motor models learnt through the relay (ClosedLoop's self-calibration on the firmware)."""
    with SimulatedMega(start=start, servos=servos, readout_model=readout_model) as mega:
        return OnBoardLoop().models(mega.backend(telemetry_ms=10), start)


def model_error(model, servo) -> float:
    """The worst relative error of ``model``'s steady speed against ``servo``'s, over every PWM
    from the dead band to 40 both ways (signed: > 0, the model is too fast there)."""
    errors = [abs(model.steady(sign * pwm)) / abs(float(servo.steady_speed(sign * pwm))) - 1
              for pwm in range(max(model.pwm_min, servo.pwm_min), 41) for sign in (1, -1)]
    return max(errors, key=abs)


def _rows_for_move(kind, servos, models, start, goal, sim, closed, profile="cubic", readout_model=None,
                   host_via_relay=True):
    robot = sim.robot
    board, host = OnBoardLoop(calibrate=False), OnBoardLoop(calibrate=False, where="host")
    if kind == "ptp":
        traj = ml.ptp(start, goal, robot=robot, profile=profile)
        q0 = traj.waypoints[0]
        play = lambda loop, b: loop.run(b, traj, models=models)  # noqa: E731
        cubic = ml.ptp(start, goal, robot=robot)  # the open-loop baseline is the paper's cubic, whatever is tracked
        baselines = {"cubic open loop": sim.run(ml.schedule(cubic, 10, servo=bench_control.calibrated(sim))).metrics(),
                     "ClosedLoop on sim": closed.run(sim, traj).metrics()}
    else:
        q0 = robot.ik(np.asarray(start, dtype=float))
        play = lambda loop, b: loop.linear(b, start, goal, models=models)  # noqa: E731
        rows = bench_control.line_rows(sim, closed, start, goal)
        baselines = {"stepping": rows["stepping"], "ClosedLoop on sim": rows["closed loop"]}
    out = dict(baselines)
    out["mirror on sim"] = play(board, sim).metrics()
    truth, ticks = _run_on_mega(servos, q0, lambda b: play(board, b), readout_model=readout_model)
    out["on board"] = {**truth.metrics(), "tick_us_median": float(np.median(ticks)) if ticks else 0.0,
                       "tick_us_max": float(max(ticks)) if ticks else 0.0}
    if host_via_relay:
        out["host via relay"] = _run_on_mega(servos, q0, lambda b: play(host, b), readout_model=readout_model)[0].metrics()
    return out


def measure(sets, *, ptp_moves=bench_control.PTP_MOVES, lines=bench_control.LINES, progress=None, profile="cubic",
            readout_model=None, host_via_relay=True):
    """Rows (dicts: kind, set, move, impl, and the metrics) for every (label, servos, calibrate)
    set and every move; the PTP moves planned with ``profile`` (a piecewise one goes to the relay
    as several segments); every servo, emulated or simulated, reading as ``readout_model`` says
    (default ideally). Without ``host_via_relay`` no "host via relay" rows (a run on a Mega per
    move fewer)."""
    out = []
    readout_model = readout_model if readout_model is not None else ml.ReadoutModel.ideal()
    for label, servos, calibrate in sets:
        sim = ml.SimBackend("rrr-scara", servos=servos, readout_model=readout_model)
        first = sim.robot.ik(np.asarray(ptp_moves[0][0] if ptp_moves else lines[0][0], dtype=float))
        models = (_calibrated_models(servos, first, readout_model) if calibrate
                  else tuple(ml.control.MotorModel.nominal() for _ in servos))
        if calibrate:
            print(f"# {label}: calibrated through the relay, worst speed error per joint "
                  + " ".join(f"{model_error(m, s):+.1%}" for m, s in zip(models, servos)), flush=True)
        closed = ml.ClosedLoop()  # self-calibrates once on this set's simulator
        for kind, moves in (("ptp", ptp_moves), ("line", lines)):
            for i, (a, b) in enumerate(moves):
                rows = _rows_for_move(kind, servos, models, a, b, sim, closed, profile, readout_model, host_via_relay)
                for impl, m in rows.items():
                    out.append({"kind": kind, "set": label, "move": i, "impl": impl, **m})
        if progress:
            progress(label)
    return out


def _pick(rows, kind, impl, key):
    return np.array([r[key] for r in rows if r["kind"] == kind and r["impl"] == impl])


def _ratio(rows, kind, impl, base, key):
    index = {(r["set"], r["move"]): r[key] for r in rows if r["kind"] == kind and r["impl"] == base}
    return np.array([r[key] / max(index[(r["set"], r["move"])], 1e-12) for r in rows if r["kind"] == kind and r["impl"] == impl])


def figures(rows, impl: str) -> dict[str, float]:
    """The HOST_FIGURES quantities for one implementation."""
    out = {}
    ptp, line = _pick(rows, "ptp", impl, "final_tcp_error_mm"), _pick(rows, "line", impl, "final_tcp_error_mm")
    if ptp.size:
        out["PTP final TCP error, median (mm)"] = float(np.median(ptp))
        out["PTP final TCP error, worst (mm)"] = float(ptp.max())
        out["PTP peak jerk / open-loop cubic's, worst"] = float(_ratio(rows, "ptp", impl, "cubic open loop", "peak_jerk").max())
    if line.size:
        out["line max deviation, worst (mm)"] = float(_pick(rows, "line", impl, "max_line_deviation_mm").max())
        out["line final TCP error, median (mm)"] = float(np.median(line))
        out["line RMS jerk / stepping's, median"] = float(np.median(_ratio(rows, "line", impl, "stepping", "rms_jerk")))
        out["line duration / stepping's, median"] = float(np.median(_ratio(rows, "line", impl, "stepping", "duration_s")))
    return out


def goals(rows, host: dict[str, float] | None = None) -> list[tuple[str, float, float, bool]]:
    """The on-board figures against 2x the host-side controller's (``host``, default
    HOST_FIGURES): (what, measured, limit, met)."""
    host = HOST_FIGURES if host is None else host
    return [(what, value, 2 * host[what], value <= 2 * host[what])
            for what, value in figures(rows, "on board").items() if what in host]


def agreement(rows, against: str = "host via relay") -> list[dict]:
    """Per move: the on-board final TCP error and that of the same algorithm in Python (``against``:
    through the relay at the host's pace, or the mirror on the simulator), and whether they agree
    within AGREEMENT_MM (or both meet the PTP goal of 0.3 mm)."""
    host = {(r["kind"], r["set"], r["move"]): r["final_tcp_error_mm"] for r in rows if r["impl"] == against}
    out = []
    for r in rows:
        if r["impl"] != "on board":
            continue
        other = host[(r["kind"], r["set"], r["move"])]
        mine = r["final_tcp_error_mm"]
        out.append({"kind": r["kind"], "set": r["set"], "move": r["move"], "on board": mine, against: other,
                    "within": abs(mine - other) <= AGREEMENT_MM or max(mine, other) <= 0.3})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="motor seeds (default 3, nominal models)")
    parser.add_argument("--perturbed", type=int, default=3, help="perturbed sets (default 3, self-calibrated)")
    parser.add_argument("--profile", default="cubic",
                        help="the PTP moves' profile (default cubic; trapezoid, scurve, ...)")
    parser.add_argument("--readout", choices=tuple(bench_control.READOUT_SETS), default="ideal",
                        help="how every servo reads, emulated and simulated (bench_control.READOUT_SETS; default "
                             "ideal, HOST_FIGURES' readout); on another, the goals are 2x the same run's "
                             "ClosedLoop on sim")
    args = parser.parse_args()
    readout_model = bench_control.READOUT_SETS[args.readout]
    print(f"# readout: {readout_model!r}", flush=True)
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    start = time.perf_counter()
    sets = [(f"seed {s}", ml.servo_set(3, seed=s), False) for s in range(args.seeds)]
    sets += [(f"perturbed {i}", bench_control.perturbed_servos(i), True) for i in range(args.perturbed)]
    done = lambda label: print(f"# {label} done after {time.perf_counter() - start:.0f} s", flush=True)  # noqa: E731
    rows = measure(sets, progress=done, profile=args.profile, readout_model=readout_model)
    bench_control.print_rows(rows, "impl")
    print()
    impls = ("on board", "host via relay", "mirror on sim", "ClosedLoop on sim")
    table = {impl: figures(rows, impl) for impl in impls}
    print(f"{'':44}" + "".join(f"{impl:>19}" for impl in impls))
    for what in HOST_FIGURES:
        print(f"{what:44}" + "".join(f"{table[impl].get(what, float('nan')):19.3f}" for impl in impls))
    ticks = _pick(rows, "ptp", "on board", "tick_us_median")
    worst = max(_pick(rows, "ptp", "on board", "tick_us_max").max(), _pick(rows, "line", "on board", "tick_us_max").max())
    print(f"\non board, one tick's decision on the Mega: median {np.median(ticks) / 1000:.2f} ms, worst {worst / 1000:.2f} ms (period 10 ms)")
    for against in ("host via relay", "mirror on sim"):
        agree = agreement(rows, against)
        gaps = np.array([abs(a["on board"] - a[against]) for a in agree])
        print(f"on board vs {against}, |difference| of final TCP error: median {np.median(gaps):.3f} mm, worst "
              f"{gaps.max():.3f} mm; {sum(a['within'] for a in agree)} of {len(agree)} within {AGREEMENT_MM:g} mm "
              "(or both under 0.3 mm)")
    print()
    host = HOST_FIGURES if readout_model.is_ideal else table["ClosedLoop on sim"]
    for what, value, limit, met in goals(rows, host):
        print(f"{'met ' if met else 'MISSED'} on board {what}: {value:.3f} (2x the host-side {host[what]:.3g} = {limit:.3g})")
    print(f"\n{len(rows)} rows in {time.perf_counter() - start:.0f} s; {len(RETRIES)} runs started again after the "
          "host stalled past the relay's watchdog (FAULT TIMEOUT)")


if __name__ == "__main__":
    main()
