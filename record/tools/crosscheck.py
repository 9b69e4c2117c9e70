#!/usr/bin/env python3
"""Decodes sea-record files with an independent ros2msg/CDR implementation (the `mcap` and
`mcap-ros2-support` Python packages, the same schema parsing Foxglove does) and checks that
every /sea/telemetry message is intact and the sequence numbers are contiguous.

    pip install mcap-ros2-support   # not a dependency of the project; optional check
    python3 record/tools/crosscheck.py [--allow-gaps] [--first N] [--sequences] FILE.mcap...

Each file is opened with `mcap.reader.make_reader` as any user would (a file without summary
section is scanned linearly), chunk CRCs validated. A message is intact when it decodes with
the recorded schema, its actuator list has `actuator_count` entries, its MCAP sequence is the
low 32 bits of the frame's `sequence` and its log time is the frame's `timestamp_ns`.
Sequence numbers must be contiguous (`--allow-gaps`: increasing, for a subscriber's
recording, which misses cycles), from N with `--first N`. With `--sequences` prints each
file's sequence numbers on one line: `sequences: 1 2 3 ...`. With `--units` prints, for each
actuator of the file's last /sea/info message, its motion and the units of its telemetry:
`units: 1 knee rotary effort=N·m displacement=rad velocity=rad/s stiffness=N·m/rad`.
With `--log` checks every /sea/log message (schema `foxglove.Log`, JSON: `timestamp` {sec,
nsec} equal to the MCAP log time, `level` 1..5, `message`, `name`, `file` strings, `line`
integer, `fields` an object) and prints each as one JSON line: `log: {"level": ..., ...}`.

Exit status 0 when every file passes; prints per file the count and the first and last
frame's actuator 0.
"""
import argparse
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def check_log(path: str) -> bool:
    """Checks and prints the /sea/log messages of `path` (see the module docs)."""
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f, validate_crcs=True).iter_messages(
                topics=["/sea/log"]):
            where = f"{path}: log message {message.sequence}"
            if schema is None or schema.name != "foxglove.Log" or schema.encoding != "jsonschema" \
                    or channel.message_encoding != "json":
                print(f"{where}: schema {schema and schema.name!r}, encoding "
                      f"{channel.message_encoding!r}: foxglove.Log in json expected")
                return False
            log = json.loads(message.data)
            ts = log.get("timestamp", {})
            if ts.get("sec", -1) * 1_000_000_000 + ts.get("nsec", -1) != message.log_time \
                    or not 0 <= ts.get("nsec", -1) < 1_000_000_000:
                print(f"{where}: timestamp {ts} against log time {message.log_time}")
                return False
            kinds = {"level": int, "message": str, "name": str, "file": str, "line": int,
                     "fields": dict}
            wrong = [k for k, t in kinds.items() if not isinstance(log.get(k), t)]
            if wrong or not 1 <= log["level"] <= 5:
                print(f"{where}: fields {wrong} missing or of the wrong type, or level "
                      f"{log.get('level')}: {log}")
                return False
            print("log: " + json.dumps({"log_time": message.log_time, **log}, sort_keys=True))
    return True


def check(path: str, allow_gaps: bool, first_expected, sequences: bool, units: bool) -> bool:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        count, first, last, previous, seen = 0, None, None, None, []
        for _, _, message, ros in reader.iter_decoded_messages(topics=["/sea/telemetry"]):
            where = f"{path}: frame {ros.sequence}"
            if previous is None and first_expected is not None and ros.sequence != first_expected:
                print(f"{where}: the first frame, {first_expected} expected")
                return False
            if previous is not None:
                if ros.sequence <= previous or (not allow_gaps and ros.sequence != previous + 1):
                    print(f"{where}: after {previous}")
                    return False
            if len(ros.actuators) != min(ros.actuator_count, 64):
                print(f"{where}: {len(ros.actuators)} actuators, count {ros.actuator_count}")
                return False
            if message.sequence != ros.sequence & 0xFFFFFFFF:
                print(f"{where}: MCAP sequence {message.sequence}")
                return False
            if message.log_time != ros.timestamp_ns:
                print(f"{where}: log time {message.log_time}, timestamp {ros.timestamp_ns}")
                return False
            previous = ros.sequence
            first = first or ros
            last = ros
            count += 1
            seen.append(ros.sequence)
    with open(path, "rb") as f:
        infos = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/sea/info"])]
    print(f"{path}: {count} telemetry messages decoded, intact, "
          f"{'increasing' if allow_gaps else 'contiguous'}; {len(infos)} info messages")
    described = infos[-1]["actuators"] if infos else []
    effort = (described[0].get("units") or {}).get("effort", "?") if described else "?"
    for name, ros in (("first", first), ("last", last)):
        if ros is not None and ros.actuators:
            a = ros.actuators[0]
            print(f"{name}: sequence {ros.sequence} t {ros.timestamp_ns} ns actuator 0 "
                  f"measured {a.measured_force} {effort} desired {a.desired_force} {effort} "
                  f"state {a.state}")
    if units:
        for a in described:
            u = a.get("units") or {}
            print(f"units: {a['index']} {a['name']} {a.get('motion', '-')} "
                  + " ".join(f"{k}={u.get(k, '-')}" for k in
                             ("effort", "displacement", "velocity", "stiffness")))
    if sequences:
        print("sequences:", " ".join(str(s) for s in seen))
    return True


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--allow-gaps", action="store_true")
    p.add_argument("--first", type=int)
    p.add_argument("--sequences", action="store_true")
    p.add_argument("--units", action="store_true")
    p.add_argument("--log", action="store_true")
    p.add_argument("files", nargs="+")
    a = p.parse_args()
    ok = all([check(f, a.allow_gaps, a.first, a.sequences, a.units)
              and (not a.log or check_log(f)) for f in a.files])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
