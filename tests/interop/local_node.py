#!/usr/bin/env python3
"""python-canopen's LocalNode (its SDO server, which sead did not write) serving one writable
VISIBLE_STRING object, for the test of sea-protocol's SDO client against it.

    local_node.py CHANNEL NODE_ID INDEX

Serves INDEX:00 on node NODE_ID. Commands on stdin, one per line, each answered on stdout
with one line: "set HEX" stores the value HEX (answer "ok"); "get" answers the stored value
in hex (what the last SDO download left). Prints "ready" once it listens; exits at EOF.
"""
import sys

import canopen
from canopen.objectdictionary import ODVariable, VISIBLE_STRING


def main(args):
    channel, node_id, index = args[0], int(args[1]), int(args[2], 0)
    od = canopen.ObjectDictionary()
    var = ODVariable("long string", index, 0)
    var.data_type = VISIBLE_STRING
    var.access_type = "rw"
    var.default = ""
    od.add_object(var)
    network = canopen.Network()
    network.connect(interface="socketcan", channel=channel)
    node = canopen.LocalNode(node_id, od)
    network.add_node(node)
    print("ready", flush=True)
    for line in sys.stdin:
        command = line.split()
        if command[:1] == ["set"]:
            value = bytes.fromhex(command[1]) if len(command) > 1 else b""
            node.set_data(index, 0, value, check_writable=False)
            print("ok", flush=True)
        elif command == ["get"]:
            print(node.get_data(index, 0).hex(), flush=True)
        else:
            print(f"unknown command {line!r}", flush=True)
    network.disconnect()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
