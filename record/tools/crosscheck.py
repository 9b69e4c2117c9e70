#!/usr/bin/env python3
"""Decodes a sea-record file with an independent ros2msg/CDR implementation (the `mcap` and
`mcap-ros2-support` Python packages, the same schema parsing Foxglove does) and checks that
the /sea/telemetry sequence numbers are contiguous and every message decodes.

    pip install mcap-ros2-support   # not a dependency of the project; optional check
    python3 record/tools/crosscheck.py out.mcap

Exit status 0 when every message decoded and the sequence is contiguous; prints the first
and last frame's actuator 0.
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str) -> int:
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        count, first, last, expected = 0, None, None, None
        for _, _, _, ros in reader.iter_decoded_messages(topics=["/sea/telemetry"]):
            if expected is not None and ros.sequence != expected:
                print(f"gap: sequence {ros.sequence} after {expected - 1}")
                return 1
            if len(ros.actuators) != min(ros.actuator_count, 64):
                print(f"frame {ros.sequence}: {len(ros.actuators)} actuators, count {ros.actuator_count}")
                return 1
            expected = ros.sequence + 1
            first = first or ros
            last = ros
            count += 1
    with open(path, "rb") as f:
        infos = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/sea/info"])]
    print(f"{count} telemetry messages decoded, contiguous; {len(infos)} info messages")
    for name, ros in (("first", first), ("last", last)):
        if ros is not None and ros.actuators:
            a = ros.actuators[0]
            print(f"{name}: sequence {ros.sequence} t {ros.timestamp_ns} ns actuator 0 "
                  f"measured {a.measured_force} N desired {a.desired_force} N state {a.state}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
