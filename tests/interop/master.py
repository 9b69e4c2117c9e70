#!/usr/bin/env python3
"""python-canopen as the CANopen master of sea-sim's drives (issue 12 item 6, second part).

    master.py CHANNEL NODE_ID:FILE.eds:MODE [NODE_ID:FILE.eds:MODE ...]

For each node, its dictionary from the EDS file (python-canopen's parser): wait for its
heartbeat; SDO-read device type, identity 0x1018, the strings 0x1008/0x1009/0x100A (longer
than 4 bytes: segmented uploads) and every subindex of 0x1400/0x1600/0x1800/0x1A00; read its
PDO configuration over SDO and set up the CiA 402 state machine (BaseNode402); write the mode
of operation MODE to 0x6060; start it (NMT) and take it to OPERATION ENABLED and back to
SWITCH ON DISABLED, the controlword in RPDO1 and the statusword from TPDO1. A cycle thread
plays the master's part of a cyclic synchronous bus: every CYCLE seconds the RPDO1 of every
started node, then SYNC (python-canopen's producer). At OPERATION ENABLED (command zero, the
plant at rest) one TPDO1 is kept: its bytes, python-canopen's decode of it through the map it
read (names and types from the EDS) and an SDO read of each mapped object.

Prints one JSON object on stdout: {"nodes": {"ID": {...}}}. Exits non-zero with the
exception when any step fails.
"""
import json
import sys
import threading

import canopen

# The SYNC period: 5 ms (sea-sim in lockstep advances one control period per SYNC).
CYCLE = 0.005
# python-canopen's state-machine timeouts (0.8 s for a state change, 0.2 s for a TPDO) are
# for a drive on real hardware; the vcan stage runs in an emulated (TCG) guest on shared cores.
SLOW = 10.0


class Cycle(threading.Thread):
    """RPDO1 of each started node, then SYNC, every CYCLE seconds, until stopped."""

    def __init__(self, network):
        super().__init__(daemon=True)
        self.network = network
        self.nodes = []
        self.stop = threading.Event()
        self.syncs = 0

    def run(self):
        while not self.stop.wait(CYCLE):
            for node in list(self.nodes):
                node.rpdo[1].transmit()
            self.network.sync.transmit()
            self.syncs += 1


def record(node, index):
    return {str(v.subindex): node.sdo[index][v.subindex].raw
            for v in node.object_dictionary[index].values()}


def run_node(network, cycle, node_id, eds, mode):
    node = canopen.BaseNode402(node_id, eds)
    network.add_node(node)
    node.TIMEOUT_SWITCH_STATE_FINAL = SLOW
    node.TIMEOUT_SWITCH_STATE_SINGLE = SLOW
    node.TIMEOUT_CHECK_TPDO = SLOW
    node.sdo.RESPONSE_TIMEOUT = SLOW
    out = {"nmt_at_start": node.nmt.wait_for_heartbeat(timeout=SLOW)}
    out["device_type"] = node.sdo[0x1000].raw
    out["identity"] = record(node, 0x1018)
    for index, key in [(0x1008, "device_name"), (0x1009, "hardware_version"),
                       (0x100A, "software_version")]:
        out[key] = node.sdo[index].raw
    out["pdo_parameters"] = {f"{i:04X}": record(node, i)
                             for i in (0x1400, 0x1600, 0x1800, 0x1A00)}
    node.setup_402_state_machine(read_pdos=True)
    out["tpdo1_map"] = [{"index": v.index, "subindex": v.subindex, "name": v.name,
                         "bits": v.length} for v in node.tpdo[1]]
    node.sdo[0x6060].raw = mode
    out["mode_display"] = node.sdo[0x6061].raw
    states = []
    node.tpdo[1].add_callback(lambda _map: states.append(node.state)
                              if not states or states[-1] != node.state else None)
    cycle.nodes.append(node)
    node.nmt.state = "OPERATIONAL"
    if node.tpdo[1].wait_for_reception(timeout=SLOW) is None:
        raise RuntimeError(f"node {node_id}: no TPDO1 once operational")
    out["state_operational"] = node.state
    node.state = "OPERATION ENABLED"
    out["state_enabled"] = node.state
    # One TPDO1 at rest, and the same objects over SDO.
    if node.tpdo[1].wait_for_reception(timeout=SLOW) is None:
        raise RuntimeError(f"node {node_id}: no TPDO1 when enabled")
    tpdo = node.tpdo[1]
    out["tpdo1"] = {
        "data": bytes(tpdo.data).hex(),
        "values": {f"{v.index:04X}:{v.subindex:02X}": v.raw for v in tpdo},
        "sdo": {f"{v.index:04X}:{v.subindex:02X}": node.sdo[v.index][v.subindex].raw
                if isinstance(node.object_dictionary[v.index], canopen.objectdictionary.ODRecord)
                else node.sdo[v.index].raw for v in tpdo},
    }
    node.state = "SWITCH ON DISABLED"
    out["state_disabled"] = node.state
    out["states_seen"] = states
    cycle.nodes.remove(node)
    node.nmt.state = "PRE-OPERATIONAL"
    return out


def main(args):
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    channel, specs = args[0], args[1:]
    network = canopen.Network()
    network.connect(interface="socketcan", channel=channel)
    cycle = Cycle(network)
    cycle.start()
    result = {"nodes": {}}
    try:
        for spec in specs:
            node_id, eds, mode = spec.split(":")
            result["nodes"][node_id] = run_node(network, cycle, int(node_id), eds, int(mode))
    finally:
        cycle.stop.set()
        cycle.join()
        network.disconnect()
    result["syncs"] = cycle.syncs
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
