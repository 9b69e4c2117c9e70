#!/usr/bin/env python3
"""Runs a command as systemd runs a service whose output goes to the journal, with a real
systemd-journald of its own, and writes the command's journal entries as journalctl reads
them back: one JSON object per line (`journalctl -o json`).

    unshare --mount --propagation private python3 journal_ns.py OUT.jsonl -- COMMAND ARGS...

Needs root and a mount namespace of its own (unshare): it mounts a tmpfs over /run (seen by
this process and its children only) and starts systemd-journald there, which binds
journald's fixed native socket /run/systemd/journal/socket and keeps a runtime journal in
/run/log/journal. The command gets JOURNAL_STREAM set to the device and inode of its stderr
(this process's stderr, inherited), as systemd sets it for a service, so a program that
checks for it (sd_journal_stream_fd(3)) logs natively. SIGTERM and SIGINT are passed on to
the command. After it exits, `journalctl --sync` has journald write what it holds, and
`journalctl -o json _PID=<the command's pid>` reads the entries back into OUT.jsonl; then
journald is stopped and this process exits with the command's status. On its stderr it says
`journal_ns: pid N` (the command's pid) once the command runs.
"""
import os
import signal
import subprocess
import sys
import time

JOURNALD = "/lib/systemd/systemd-journald"
SOCKET = "/run/systemd/journal/socket"
JOURNAL_DIR = "/run/log/journal"


def main() -> int:
    if len(sys.argv) < 4 or sys.argv[2] != "--":
        print(__doc__, file=sys.stderr)
        return 2
    out_path, command = sys.argv[1], sys.argv[3:]
    if not os.access(JOURNALD, os.X_OK):
        print(f"journal_ns: no {JOURNALD} (apt-get install systemd)", file=sys.stderr)
        return 2
    subprocess.run(["mount", "-t", "tmpfs", "-o", "mode=0755", "journal-ns", "/run"],
                   check=True)
    os.makedirs(os.path.dirname(SOCKET))
    os.makedirs(JOURNAL_DIR)
    journald = subprocess.Popen([JOURNALD], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    # Bounded wait for journald's socket (a condition polled, not a pacing).
    deadline = time.monotonic() + 20
    while not os.path.exists(SOCKET):
        if journald.poll() is not None or time.monotonic() > deadline:
            print("journal_ns: systemd-journald did not come up", file=sys.stderr)
            return 2
        time.sleep(0.05)
    stream = os.fstat(2)
    env = dict(os.environ, JOURNAL_STREAM=f"{stream.st_dev}:{stream.st_ino}")
    child = subprocess.Popen(command, env=env)
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda signum, _frame: child.send_signal(signum))
    print(f"journal_ns: pid {child.pid}", file=sys.stderr, flush=True)
    while True:
        try:
            status = child.wait()
            break
        except InterruptedError:
            continue
    subprocess.run(["journalctl", "--sync"], check=True)
    with open(out_path, "w", encoding="utf-8") as out:
        subprocess.run(["journalctl", "-D", JOURNAL_DIR, "-o", "json", "--no-pager",
                        f"_PID={child.pid}"], stdout=out, check=True)
    journald.terminate()
    journald.wait()
    return status if status >= 0 else 128 - status


if __name__ == "__main__":
    sys.exit(main())
