#!/usr/bin/env python3
"""Loads EDS files with python-canopen (canopen.import_od, an EDS parser sead did not write)
and prints, as JSON, every object it found: what the EDS tests compare with sea-sim.

    eds_dump.py NODE_ID FILE.eds [NODE_ID FILE.eds ...]

Output: {"FILE.eds": [{"index", "subindex", "name", "data_type", "access", "pdo_mappable",
"default", "record"}, ...], ...}; `default` is an int (with $NODEID resolved to NODE_ID) or
a string (VISIBLE_STRING). Exits 1 with the parser's error when a file does not load.
"""
import json
import sys

import canopen
from canopen import objectdictionary as od


def variables(obj):
    if isinstance(obj, od.ODVariable):
        yield obj, False
    else:
        for sub in obj.values():
            yield sub, True


def dump(path, node_id):
    dictionary = canopen.import_od(path, node_id)
    out = []
    for obj in dictionary.values():
        for var, in_record in variables(obj):
            out.append({
                "index": var.index,
                "subindex": var.subindex,
                "name": var.name,
                "data_type": var.data_type,
                "access": var.access_type,
                "pdo_mappable": bool(var.pdo_mappable),
                "default": var.default,
                "record": in_record,
            })
    return out


def main(args):
    if len(args) % 2 or not args:
        print(__doc__, file=sys.stderr)
        return 2
    result = {}
    for node_id, path in zip(args[0::2], args[1::2]):
        result[path] = dump(path, int(node_id))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
