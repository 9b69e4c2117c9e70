"""libseaclient through ctypes: where the library is, and the prototype of every function of
client-c/include/sea_client.h this package calls (python/tests/test_client.py checks them
against the header's declarations, type by type)."""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
from pathlib import Path

import numpy as np

#: Environment variable naming the library to load instead of the packaged one (the tests
#: point it at the workspace's build).
LIBRARY_ENV = "SEA_CLIENT_LIBRARY"


def _find_library() -> str:
    explicit = os.environ.get(LIBRARY_ENV)
    if explicit:
        return explicit
    packaged = Path(__file__).with_name("libseaclient.so")
    if packaged.is_file():
        return str(packaged)
    system = ctypes.util.find_library("seaclient")
    if system:
        return system
    raise ImportError(
        "libseaclient not found: install the package with `pip install ./python` from the "
        f"sead repository (it builds the library), or set {LIBRARY_ENV} to its path"
    )


class SeaRefusal(ctypes.Structure):
    """The header's SeaRefusal."""

    _fields_ = [
        ("result", ctypes.c_uint32),
        ("actuator", ctypes.c_uint32),
        ("owner_client_id", ctypes.c_uint64),
        ("owner_pid", ctypes.c_uint32),
        ("waiting_for", ctypes.c_uint32),
    ]


class SeaSetpointBounds(ctypes.Structure):
    """The header's SeaSetpointBounds."""

    _fields_ = [
        ("force_max", ctypes.c_double),
        ("kp_max", ctypes.c_double),
        ("kd_max", ctypes.c_double),
        ("position_min", ctypes.c_double),
        ("position_max", ctypes.c_double),
        ("velocity_max", ctypes.c_double),
    ]


_client = ctypes.c_void_p
_status = ctypes.c_int
_u32, _u64, _f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double
_bool_p = ctypes.POINTER(ctypes.c_bool)

#: name: (restype, argtypes) of every function used, as the header declares them.
PROTOTYPES: dict[str, tuple[object, list[object]]] = {
    "sea_contract_version": (_u32, []),
    "sea_last_error_message": (ctypes.c_char_p, []),
    "sea_last_refusal": (ctypes.c_bool, [ctypes.POINTER(SeaRefusal)]),
    "sea_status_name": (ctypes.c_char_p, [_u32]),
    "sea_control_result_name": (ctypes.c_char_p, [_u32]),
    "sea_fault_name": (ctypes.c_char_p, [_u32]),
    "sea_telemetry_layout": (ctypes.c_char_p, []),
    "sea_connect": (_status, [ctypes.c_char_p, _u64, ctypes.POINTER(_client)]),
    "sea_client_free": (None, [_client]),
    "sea_reconnect": (_status, [_client]),
    "sea_claim": (_status, [_client, _u64]),
    "sea_release": (_status, [_client, _u64]),
    "sea_enable": (_status, [_client, _u64]),
    "sea_disable": (_status, [_client, _u64]),
    "sea_clear_faults": (_status, [_client, _u64]),
    "sea_set_gains": (_status, [_client, _u64, _f64, _f64, _f64, _f64]),
    "sea_refresh_info": (_status, [_client]),
    "sea_stage_force": (_status, [_client, _u32, _f64]),
    "sea_stage_impedance": (_status, [_client, _u32, _f64, _f64, _f64, _f64, _f64]),
    "sea_stage_off": (_status, [_client, _u32]),
    "sea_publish": (_status, [_client]),
    "sea_set_setpoint_bounds": (_status, [_client, _u32, ctypes.POINTER(SeaSetpointBounds)]),
    "sea_wait_cycle": (_status, [_client, _u64, _bool_p]),
    "sea_take_cycle_events": (_status, [_client, _bool_p]),
    "sea_cycle_fd": (ctypes.c_int, [_client]),
    "sea_telemetry": (_status, [_client, ctypes.POINTER(ctypes.c_void_p)]),
    "sea_check_publishing": (_status, [_client, _u64]),
    "sea_daemon_gone": (ctypes.c_bool, [_client]),
    "sea_actuator_count": (_u32, [_client]),
    "sea_period_ns": (_u64, [_client]),
    "sea_daemon_epoch": (_u64, [_client]),
    "sea_daemon_pid": (_u32, [_client]),
    "sea_client_id": (_u64, [_client]),
    "sea_claimed": (_u64, [_client]),
    "sea_actuator_motion": (ctypes.c_uint8, [_client, _u32]),
    "sea_actuator_owner": (_u64, [_client, _u32]),
    "sea_actuator_name": (ctypes.c_char_p, [_client, _u32]),
    "sea_instance_name": (ctypes.c_char_p, [_client]),
}


def _load() -> ctypes.CDLL:
    lib = ctypes.CDLL(_find_library())
    for name, (restype, argtypes) in PROTOTYPES.items():
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    return lib


lib = _load()


def status_names() -> dict[int, str]:
    """Every status code the library defines, with its stable name (0 is "ok")."""
    names = {}
    code = 0
    while True:
        name = lib.sea_status_name(code).decode()
        if name == "unknown":
            return names
        names[code] = name
        code += 1


def fault_names() -> dict[int, str]:
    """Every fault bit (the value, ``1 << i``) with its name ("client_lost")."""
    names = {}
    for bit in range(32):
        name = lib.sea_fault_name(bit)
        if name is not None:
            names[1 << bit] = name.decode()
    return names


def _record(fields: list, itemsize: int) -> np.dtype:
    return np.dtype(
        {
            "names": [f[0] for f in fields],
            "formats": [f[1] for f in fields],
            "offsets": [f[2] for f in fields],
            "itemsize": itemsize,
        }
    )


def _frame_dtypes() -> tuple[np.dtype, np.dtype, int]:
    layout = json.loads(lib.sea_telemetry_layout().decode())
    timing = layout["timing"]
    actuators = layout["actuators"]
    actuator = _record(actuators["fields"], actuators["itemsize"])
    fields = layout["fields"]
    frame = np.dtype(
        {
            "names": [f[0] for f in fields] + ["timing", "actuators"],
            "formats": [f[1] for f in fields]
            + [_record(timing["fields"], timing["itemsize"]), (actuator, (actuators["count"],))],
            "offsets": [f[2] for f in fields] + [timing["offset"], actuators["offset"]],
            "itemsize": layout["itemsize"],
        }
    )
    return frame, actuator, actuators["count"]


#: numpy dtypes of the telemetry frame and of one actuator's entry, and the slot count (64).
FRAME_DTYPE, ACTUATOR_DTYPE, MAX_ACTUATORS = _frame_dtypes()
