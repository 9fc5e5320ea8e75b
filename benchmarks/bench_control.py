"""Closed-loop tracking against the paper's ways of moving, on the simulated rrr-scara.

For every servo set (motor seeds 0..S-1 of ``ml.servo_set``, and perturbed sets whose dynamics
parameters are each drawn within ±25 % of the defaults) and every move, one row per controller:

- PTP moves: group A (the servo's own move-to-angle), the cubic and the quintic plan played open
  loop (10 slots), and the cubic plan tracked in closed loop (``ml.ClosedLoop``);
- lines: the synchronised cubic line open loop (Fig. 10), min-velocity stepping (Fig. 13) and
  the closed-loop floor-aware line.

The open-loop baselines and stepping get each motor's own dead band as their lowest PWM (see
:func:`calibrated`); the closed loop learns it itself (self-calibration, once per servo set).

Then the closed loop's CPU time per move (lesson 9 simulates a move per click), and the issue's
goals, each with the figure measured. Every number comes from
``Recording.metrics()``. With ``--controller onboard`` the closed loop is the relay's on-board
algorithm run from Python (``ml.OnBoardLoop`` on the simulator) instead of ``ml.ClosedLoop``.
Run: python benchmarks/bench_control.py [--seeds 10] [--perturbed 20] [--controller onboard]
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import replace

import numpy as np

import morolab as ml

#: Point-to-point moves across the workspace (poses x, y [mm], rotZ [°]).
PTP_MOVES = [
    ((209, 0, 0), (150, -100, 0)),
    ((209, 0, 0), (180, 60, 0)),
    ((188.92, -3.77, 0), (137.38, 67.23, 0)),
    ((161.37, -113.63, 0), (100, 100, 0)),
    ((100, 150, 0), (200, -30, 0)),
    ((170, 100, 0), (110, -130, 0)),
    ((150, -100, 0), (150, 80, 0)),
    ((200, 50, 0), (90, -110, 0)),
]
#: Lines: the paper's Fig. 10 line, then four more of 80-150 mm.
LINES = [
    ((161.37, -113.63, 0), (161.37, 10.13, 0)),
    ((188.92, -3.77, 0), (137.38, 67.23, 0)),
    ((120, -120, 0), (200, -40, 0)),
    ((100, 100, 0), (190, 20, 0)),
    ((170, -60, 0), (170, 60, 0)),
]
#: Dynamics parameters the perturbed sets draw within ±25 % (the simulator's perturbed model).
PERTURBED = ml.sim.PERTURBED
#: The readout sets (issue 25): the simulator's readout as a stated model (ml.ReadoutModel), from the
#: ideal one through each of noise, age, jitter and outliers at the top of its range, to all at once.
READOUT_SETS = {
    "ideal": ml.ReadoutModel.ideal(),
    "smart servo": ml.ReadoutModel(),
    "noise 0.2°": ml.ReadoutModel(sd=0.2, age=0, jitter=0, outliers=0),
    "30 ms old": ml.ReadoutModel(sd=0, age=0.03, jitter=0.001, outliers=0),
    "10 ms jitter": ml.ReadoutModel(sd=0, age=0.001, jitter=0.01, outliers=0),
    "1 in 10 off": ml.ReadoutModel(sd=0, age=0, jitter=0, outliers=0.1),
    "all of them": ml.ReadoutModel(sd=0.2, age=0.03, jitter=0.001, outliers=0.1),
}


def perturbed_servos(index: int, joints: int = 3, spread: float = 0.25) -> tuple[ml.ServoDynamics, ...]:
    """Servo set ``index`` of the perturbed ensemble (``ml.sim.perturbed_servo_set``)."""
    return ml.sim.perturbed_servo_set(index, joints, spread)


def servo_sets(seeds: int, perturbed: int):
    """(label, servos) for motor seeds 0..seeds-1, then perturbed sets 0..perturbed-1."""
    for seed in range(seeds):
        yield f"seed {seed}", ml.servo_set(3, seed=seed)
    for index in range(perturbed):
        yield f"perturbed {index}", perturbed_servos(index)


def calibrated(sim) -> tuple[ml.Servo, ...]:
    """The paper's calibration with each motor's own dead band as its lowest PWM: what a user
    who measured the dead band gives the open-loop baselines (with PWM 8, a motor whose dead
    band is 9 or 10 would not turn at all)."""
    return tuple(replace(ml.PAPER, name=f"paper, dead band {s.pwm_min}", pwm_min=s.pwm_min) for s in sim.servos)


def ptp_rows(sim, ctl, start, goal) -> dict[str, dict]:
    """Metrics per controller for one PTP move."""
    robot = sim.robot
    cubic = ml.ptp(start, goal, robot=robot)
    quintic = ml.ptp(start, goal, robot=robot, profile="quintic")
    servos = calibrated(sim)
    rows = {
        "group A": sim.run_group_a(cubic.waypoints[0], cubic.waypoints[-1]).metrics(),
        "cubic open loop": sim.run(ml.schedule(cubic, 10, servo=servos)).metrics(),
        "quintic open loop": sim.run(ml.schedule(quintic, 10, servo=servos)).metrics(),
    }
    cpu = time.process_time()
    rows["closed loop"] = ctl.run(sim, cubic).metrics()
    rows["closed loop"]["cpu_s"] = time.process_time() - cpu
    rows["closed loop"]["plan_s"] = cubic.duration
    return rows


def line_rows(sim, ctl, start, goal) -> dict[str, dict]:
    """Metrics per controller for one line."""
    robot = sim.robot
    synced = ml.linear(start, goal, robot=robot, resolution=5)
    rec = sim.run(ml.schedule(synced, 10, servo=calibrated(sim)))
    rows = {"synchronised open loop": replace(rec, line=np.array([start, goal], dtype=float)).metrics()}
    rows["stepping"] = ml.linear_stepping(sim, start, goal, servo=calibrated(sim)).metrics()
    cpu = time.process_time()
    rows["closed loop"] = ctl.linear(sim, start, goal).metrics()
    rows["closed loop"]["cpu_s"] = time.process_time() - cpu
    return rows


def measure(seeds: int, perturbed: int, *, ptp_moves=PTP_MOVES, lines=LINES, controller=None, progress=None,
            readout_model=None):
    """Every row: dicts with kind ('ptp' or 'line'), set, move index, controller and metrics, on
    the simulator's default readout or ``readout_model``."""
    out = []
    for label, servos in servo_sets(seeds, perturbed):
        sim = ml.SimBackend("rrr-scara", servos=servos, readout_model=readout_model)
        ctl = controller if controller is not None else ml.ClosedLoop()
        for i, (a, b) in enumerate(ptp_moves):
            for name, m in ptp_rows(sim, ctl, a, b).items():
                out.append({"kind": "ptp", "set": label, "move": i, "controller": name, **m})
        for i, (a, b) in enumerate(lines):
            for name, m in line_rows(sim, ctl, a, b).items():
                out.append({"kind": "line", "set": label, "move": i, "controller": name, **m})
        if progress:
            progress(label)
    return out


def goals(rows) -> list[tuple[str, float, float, bool]]:
    """The issue's goals: (what, measured, limit, met)."""
    def pick(kind, controller, key, subset=None):
        return np.array([r[key] for r in rows if r["kind"] == kind and r["controller"] == controller
                         and (subset is None or r["set"].startswith(subset))])

    def pair(kind, a, b, key):
        index = {(r["set"], r["move"]): r[key] for r in rows if r["kind"] == kind and r["controller"] == b}
        return np.array([r[key] / max(index[(r["set"], r["move"])], 1e-12) for r in rows
                         if r["kind"] == kind and r["controller"] == a])

    ptp_err = pick("ptp", "closed loop", "final_tcp_error_mm")
    jerk_ratio = pair("ptp", "closed loop", "cubic open loop", "peak_jerk")
    line_err = pick("line", "closed loop", "final_tcp_error_mm")
    deviation = pick("line", "closed loop", "max_line_deviation_mm")
    rms_ratio = pair("line", "closed loop", "stepping", "rms_jerk")
    time_ratio = pair("line", "closed loop", "stepping", "duration_s")
    return [
        ("PTP final TCP error, median (mm)", float(np.median(ptp_err)), 0.3, bool(np.median(ptp_err) <= 0.3)),
        ("PTP final TCP error, worst (mm)", float(ptp_err.max()), 1.0, bool(ptp_err.max() <= 1.0)),
        ("PTP peak jerk / open-loop cubic's, worst", float(jerk_ratio.max()), 1.5, bool(jerk_ratio.max() <= 1.5)),
        ("line max deviation, worst (mm)", float(deviation.max()), 1.0, bool(deviation.max() <= 1.0)),
        ("line final TCP error, median (mm)", float(np.median(line_err)), 0.3, bool(np.median(line_err) <= 0.3)),
        ("line RMS jerk / stepping's, median", float(np.median(rms_ratio)), 0.5, bool(np.median(rms_ratio) <= 0.5)),
        ("line RMS jerk / stepping's, worst", float(rms_ratio.max()), 0.75, bool(rms_ratio.max() <= 0.75)),
        ("line duration / stepping's, median", float(np.median(time_ratio)), 1.0, bool(np.median(time_ratio) <= 1.0)),
    ]


def print_rows(rows, who: str) -> None:
    """One line per run: its kind, servo set, move, ``who`` ran it and its metrics."""
    header = f"{'kind':4} {'servo set':13} {'move':>4} {who:22} {'time s':>7} {'final mm':>9} {'line dev':>9} {'stops':>5} {'peak jerk':>10} {'rms jerk':>10}"
    print(header)
    print("-" * len(header))
    for r in rows:
        dev = f"{r['max_line_deviation_mm']:9.2f}" if "max_line_deviation_mm" in r else " " * 9
        print(f"{r['kind']:4} {r['set']:13} {r['move']:>4} {r[who]:22} {r['duration_s']:7.2f} "
              f"{r['final_tcp_error_mm']:9.3f} {dev} {r['stops']:5d} {r['peak_jerk']:10.3g} {r['rms_jerk']:10.3g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="motor seeds (default 10)")
    parser.add_argument("--perturbed", type=int, default=20, help="perturbed servo sets (default 20)")
    parser.add_argument("--controller", choices=("closed", "onboard"), default="closed",
                        help="the closed loop measured: ml.ClosedLoop (default) or the on-board algorithm "
                        "run from Python (ml.OnBoardLoop on the simulator; bench_onboard.py runs the firmware)")
    parser.add_argument("--readout", choices=(*READOUT_SETS, "every"), default="smart servo",
                        help="the simulator's readout (READOUT_SETS; default the Smart Servo's assumed one); "
                        "'every' measures the closed loop on each set and prints its goals per set")
    args = parser.parse_args()
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    controller = ml.OnBoardLoop() if args.controller == "onboard" else None
    if args.readout == "every":
        return per_readout_set(args.seeds, args.perturbed, controller)
    start = time.perf_counter()
    rows = measure(args.seeds, args.perturbed, controller=controller, progress=lambda label: None,
                   readout_model=READOUT_SETS[args.readout])
    print(f"readout: {args.readout}, {READOUT_SETS[args.readout]!r}")
    print_rows(rows, "controller")
    print()
    for kind, controllers in (("ptp", ("group A", "cubic open loop", "quintic open loop", "closed loop")),
                              ("line", ("synchronised open loop", "stepping", "closed loop"))):
        for subset in ("seed", "perturbed"):
            for c in controllers:
                sel = [r for r in rows if r["kind"] == kind and r["controller"] == c and r["set"].startswith(subset)]
                if not sel:
                    continue
                err = np.array([r["final_tcp_error_mm"] for r in sel])
                dur = np.median([r["duration_s"] for r in sel])
                dev = [r["max_line_deviation_mm"] for r in sel if "max_line_deviation_mm" in r]
                devs = f", deviation median {np.median(dev):.2f} / worst {np.max(dev):.2f} mm" if dev else ""
                print(f"{kind:4} {subset:9} {c:22}: final median {np.median(err):.3f} / worst {err.max():.3f} mm, "
                      f"time median {dur:.2f} s, peak jerk median {np.median([r['peak_jerk'] for r in sel]):.3g}, "
                      f"rms jerk median {np.median([r['rms_jerk'] for r in sel]):.3g}{devs}")
    closed_ptp = [r for r in rows if r["kind"] == "ptp" and r["controller"] == "closed loop"]
    longer = np.array([r["duration_s"] - r["plan_s"] for r in closed_ptp])
    print(f"\nclosed-loop PTP takes {np.median(longer):.2f} s longer than its plan (median; worst {longer.max():.2f} s), "
          f"counting the {0.3:g} s settle the recording ends with")
    closed = [r for r in rows if r["controller"] == "closed loop"]
    for kind in ("ptp", "line"):  # a set's first PTP move self-calibrates: counted on its own below
        cpu = [r["cpu_s"] for r in closed if r["kind"] == kind and not (kind == "ptp" and r["move"] == 0)]
        print(f"closed-loop {kind} CPU time per move (what a lesson waits for a simulated move): "
              f"median {np.median(cpu):.3f} s, worst {np.max(cpu):.3f} s")
    calibrating = [r["cpu_s"] for r in closed if r["kind"] == "ptp" and r["move"] == 0]
    print(f"the first move on a servo set, self-calibration included: median {np.median(calibrating):.3f} s")
    print()
    for what, value, limit, met in goals(rows):
        print(f"{'met ' if met else 'MISSED'} {what}: {value:.3f} (goal {limit:g})")
    print(f"\n{len(rows)} runs in {time.perf_counter() - start:.0f} s")


def per_readout_set(seeds: int, perturbed: int, controller) -> None:
    """The closed loop's goals on every readout set, one table: a column per goal, a row per set."""
    start = time.perf_counter()
    table = []
    for name, model in READOUT_SETS.items():
        rows = measure(seeds, perturbed, controller=controller, readout_model=model)
        table.append((name, goals(rows)))
        print(f"{name:13} {model!r}: {len(rows)} runs, {time.perf_counter() - start:.0f} s so far", flush=True)
    print(f"\n{'readout set':13} " + " | ".join(f"{what[:34]:>34}" for what, *_ in table[0][1]))
    for name, results in table:
        print(f"{name:13} " + " | ".join(f"{value:>28.3f} {'met ' if met else 'MISS'} " for _, value, _, met in results))
    print("\ngoals: " + "; ".join(f"{what} <= {limit:g}" for what, _, limit, _ in table[0][1]))
    print(f"{seeds} motor seeds and {perturbed} perturbed sets per readout set, in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
