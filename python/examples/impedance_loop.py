#!/usr/bin/env python3
"""A 1 kHz impedance loop in Python on sead (run ``sead --sim`` first).

    python examples/impedance_loop.py [--instance sim] [--actuator em] [--seconds 5]

Claims the actuator, enables its force loop and every cycle commands a virtual spring and
damper towards a target that moves sinusoidally, reading the load's position and velocity
from telemetry (a copy of each frame as numpy arrays; ``telemetry(view=True)`` would read
shared memory in place). At the end it disables and releases the
actuator and prints what the loop achieved: its rate, the jitter of its wake-ups, how long a
frame took from the daemon to this process, and frames it never saw.

``--latency N`` measures instead, as the Rust client's latency bench does, how long a force
setpoint takes from ``publish()`` to the cycle that applied it (each setpoint carries a
force no other has, found again in telemetry's ``desired_force``).

``--json`` prints the summary as one JSON line (client/benches/latency.rs reads it, to
compare it with the same loop in Rust).
"""

import argparse
import json
import math
import time

import numpy as np

import sea_client


def quantiles(values, scale=1.0):
    """p50, p90, p99 and max of values, times scale."""
    if len(values) == 0:
        return {"n": 0}
    v = np.sort(np.asarray(values, dtype=float)) * scale
    pick = lambda p: float(v[int(round((len(v) - 1) * p))])  # noqa: E731
    return {"n": len(v), "p50": pick(0.5), "p90": pick(0.9), "p99": pick(0.99), "max": pick(1.0)}


def impedance_loop(sea, actuator, seconds, stiffness, damping, amplitude, frequency, view):
    """Runs the loop (reading telemetry in place when ``view``); returns its statistics."""
    intervals, receive = [], []
    missed = 0
    last_wake = None
    last_sequence = None
    start = time.monotonic()
    cycles = 0
    while True:
        now = time.monotonic()
        if now - start >= seconds:
            break
        if not sea.wait_cycle(0.1):
            continue
        t = sea.telemetry(view=view)
        if t is None:
            continue
        woke = time.monotonic_ns()
        receive.append(woke - t.timestamp_ns)
        if last_wake is not None:
            intervals.append(woke - last_wake)
        last_wake = woke
        if last_sequence is not None and t.sequence > last_sequence + 1:
            missed += t.sequence - last_sequence - 1
        last_sequence = t.sequence
        # The law: F = k (x0(t) − x) + b (0 − v), the daemon evaluates it each cycle from
        # these parameters and its own x, v; x and v here only show what the load does.
        x = float(t.actuators["load_position"][actuator])
        target = amplitude * math.sin(2.0 * math.pi * frequency * (now - start))
        sea.set_impedance(actuator, position=target, stiffness=stiffness, damping=damping)
        sea.publish()
        cycles += 1
    elapsed = time.monotonic() - start
    return {
        "cycles": cycles,
        "rate_hz": cycles / elapsed,
        "interval_us": quantiles(intervals, 1e-3),
        "interval_std_us": float(np.std(np.asarray(intervals) * 1e-3)) if intervals else 0.0,
        "receive_us": quantiles(receive, 1e-3),
        "missed_frames": missed,
        "last_load_position_m": x if cycles else 0.0,
    }


def latency(sea, actuator, count):
    """Setpoint publish → the frame that applied it, as the Rust latency bench measures."""
    pending = []
    to_applied, to_seen, in_cycles = [], [], []
    i = 0
    deadline = time.monotonic() + 60.0
    while len(to_applied) < count and time.monotonic() < deadline:
        if not sea.wait_cycle(0.1):
            continue
        t = sea.telemetry()
        if t is None:
            continue
        seen = time.monotonic_ns()
        desired = float(t.actuators["desired_force"][actuator])
        sequence, stamp = t.sequence, t.timestamp_ns
        for pos, (value, sent, sent_sequence) in enumerate(pending):
            if value == desired:
                to_applied.append(stamp - sent)
                to_seen.append(seen - sent)
                in_cycles.append(sequence - sent_sequence)
                del pending[: pos + 1]
                break
        i += 1
        force = 1.0 + (i % 10_000) * 1e-3
        sent = time.monotonic_ns()
        sea.set_force(actuator, force)
        sea.publish()
        pending.append((force, sent, sequence))
        del pending[:-64]
    return {
        "to_applied_us": quantiles(to_applied, 1e-3),
        "to_seen_us": quantiles(to_seen, 1e-3),
        "cycles_after": quantiles(in_cycles),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", default=None, help="sead instance (default $SEA_INSTANCE or sim)")
    parser.add_argument("--actuator", default="0", help="index or name (default 0)")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--stiffness", type=float, default=2000.0, help="N/m (N·m/rad)")
    parser.add_argument("--damping", type=float, default=20.0, help="N·s/m (N·m·s/rad)")
    parser.add_argument("--amplitude", type=float, default=0.01, help="target swing, m (rad)")
    parser.add_argument("--frequency", type=float, default=1.0, help="target swing, Hz")
    parser.add_argument("--latency", type=int, default=0, metavar="N",
                        help="measure setpoint → applied over N setpoints instead")
    parser.add_argument("--view", action="store_true",
                        help="read telemetry in place (no copy; valid until the next read)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args()
    with sea_client.Client(args.instance, timeout=5.0) as sea:
        actuator = sea.index(int(args.actuator) if args.actuator.isdigit() else args.actuator)
        sea.claim(actuator)
        sea.enable(actuator)
        try:
            if args.latency:
                summary = latency(sea, actuator, args.latency)
            else:
                summary = impedance_loop(sea, actuator, args.seconds, args.stiffness,
                                         args.damping, args.amplitude, args.frequency,
                                         args.view)
        finally:
            sea.set_off(actuator)
            sea.publish()
            sea.disable(actuator)
            sea.release(actuator)
        summary["period_s"] = sea.period
    if args.json:
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key:>22}: {value}")


if __name__ == "__main__":
    main()
