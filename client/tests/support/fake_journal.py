#!/usr/bin/env python3
"""A stand-in for systemd-journald's native socket, for tests: runs a command as systemd runs
a service whose output goes to the journal, and writes every entry the command sends to the
journal as one JSON object per line.

    unshare --mount --propagation private python3 fake_journal.py OUT.jsonl -- COMMAND ARGS...

Needs root and a mount namespace of its own (unshare): it mounts a tmpfs over /run (seen by
this process and its children only) and binds /run/systemd/journal/socket there, the fixed
path of journald's native protocol. The command gets JOURNAL_STREAM set to the device and
inode of its stderr (this process's stderr, inherited), as systemd sets it, so a program
that checks for it (sd_journal_stream_fd(3)) logs natively. SIGTERM and SIGINT are passed on
to the command; after it exits the entries still queued are written, then this process
exits with the command's status. On its stderr it says `fake-journal: pid N` (the command's
pid) once the command runs.

The native protocol (systemd's "Native Journal Protocol" document): each datagram is one
entry, a sequence of fields, each `NAME=value\\n`, or for values holding a newline
`NAME\\n`, the value's length as 64-bit little-endian, the value, `\\n`. An entry too big for
a datagram comes as a sealed memfd passed with SCM_RIGHTS and an empty datagram.
"""
import array
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys

SOCKET = "/run/systemd/journal/socket"


def parse(data: bytes) -> dict:
    """The fields of one native-protocol entry (a field given twice is an error)."""
    fields, i = {}, 0
    while i < len(data):
        nl = data.index(b"\n", i)
        line = data[i:nl]
        if b"=" in line:
            name, value = line.split(b"=", 1)
            i = nl + 1
        else:
            name = line
            (size,) = struct.unpack_from("<Q", data, nl + 1)
            start = nl + 1 + 8
            value = data[start:start + size]
            if data[start + size:start + size + 1] != b"\n":
                raise ValueError(f"field {name!r}: no newline after its {size} bytes")
            i = start + size + 1
        key = name.decode()
        if key in fields:
            # tracing-journald sends each field once; a second one would be hidden here.
            raise ValueError(f"field {key!r} twice in one entry")
        fields[key] = value.decode("utf-8", "replace")
    return fields


def receive(sock: socket.socket) -> bytes:
    """One entry's bytes: the datagram, or the memfd it passed."""
    fds = array.array("i")
    data, ancillary, _, _ = sock.recvmsg(1 << 20, socket.CMSG_LEN(4 * fds.itemsize))
    for level, kind, payload in ancillary:
        if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
            fds.frombytes(payload[:len(payload) - len(payload) % fds.itemsize])
    for fd in fds:
        with os.fdopen(fd, "rb") as f:
            data = f.read()
    return data


def main() -> int:
    if len(sys.argv) < 4 or sys.argv[2] != "--":
        print(__doc__, file=sys.stderr)
        return 2
    out_path, command = sys.argv[1], sys.argv[3:]
    subprocess.run(["mount", "-t", "tmpfs", "-o", "mode=0755", "fake-journal", "/run"],
                   check=True)
    os.makedirs(os.path.dirname(SOCKET))
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(SOCKET)
    stream = os.fstat(2)
    env = dict(os.environ, JOURNAL_STREAM=f"{stream.st_dev}:{stream.st_ino}")
    child = subprocess.Popen(command, env=env)
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda signum, _frame: child.send_signal(signum))
    print(f"fake-journal: pid {child.pid}", file=sys.stderr, flush=True)
    with open(out_path, "w", encoding="utf-8") as out:
        while True:
            try:
                ready, _, _ = select.select([sock], [], [], 0.1)
            except InterruptedError:
                continue
            if ready:
                entry = parse(receive(sock))
                # An empty datagram is no entry (tracing-journald sends one to check the
                # socket when it starts; journald ignores it).
                if entry:
                    out.write(json.dumps(entry, sort_keys=True) + "\n")
                    out.flush()
            elif child.poll() is not None:
                # Exited, and nothing came for 0.1 s after: every entry it sent is in.
                break
    return child.returncode if child.returncode >= 0 else 128 - child.returncode


if __name__ == "__main__":
    sys.exit(main())
