"""The Python side of the cross-language scenarios (client-c/tests/languages.rs): the
commands and answers of client-c/examples/driver.rs, run through the sea_client package."""

import json
import math
import sys
import time

import sea_client


def failure(error: sea_client.SeaError) -> dict:
    answer = {"ok": False, "kind": error.kind, "message": error.message}
    if isinstance(error, sea_client.Refused):
        answer.update(
            result=error.result,
            owner_client_id=error.owner_client_id,
            owner_pid=error.owner_pid,
        )
    return answer


def hold(client, i, force, seconds, watch):
    end = time.monotonic() + seconds
    quiet_since = time.monotonic()
    while time.monotonic() < end:
        try:
            client.set_force(i, force)
            client.publish()
        except sea_client.SeaError:
            if not watch:
                raise
        client.wait_cycle(0.1)
        if client.telemetry() is not None:
            quiet_since = time.monotonic()
        elif watch and time.monotonic() - quiet_since > 0.5:
            # A new daemon run answers DaemonRestarted; a dead one times out.
            client.refresh_info()
            quiet_since = time.monotonic()


def main():
    client = None
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        cmd = words[0]
        if cmd == "quit":
            break
        num = [float(w) if i > 0 else math.nan for i, w in enumerate(words)] if cmd != "connect" else []
        try:
            if cmd == "connect":
                if client is not None:
                    client.close()
                client = None
                client = sea_client.Client(words[1], timeout=float(words[2]) / 1000.0)
            elif cmd in ("claim", "release", "enable", "disable", "clear"):
                mask = int(words[1])
                actuators = [i for i in range(64) if mask >> i & 1]
                method = "clear_faults" if cmd == "clear" else cmd
                getattr(client, method)(actuators)
            elif cmd == "force":
                client.set_force(int(words[1]), num[2])
            elif cmd == "impedance":
                client.set_impedance(
                    int(words[1]), force_ff=num[2], stiffness=num[3], damping=num[4],
                    position=num[5], velocity=num[6],
                )
            elif cmd == "bounds":
                client.set_setpoint_bounds(int(words[1]), force_max=num[2])
            elif cmd == "publish":
                client.publish()
            elif cmd in ("hold", "watch"):
                hold(client, int(words[1]), num[2], num[3], cmd == "watch")
            else:
                print(f"driver: unknown command {cmd}", file=sys.stderr)
                sys.exit(2)
            answer = {"ok": True, "client_id": client.client_id if client else 0}
        except sea_client.SeaError as error:
            answer = failure(error)
        answer["cmd"] = cmd
        print(json.dumps(answer, ensure_ascii=False), flush=True)
    if client is not None:
        client.close()


if __name__ == "__main__":
    main()
