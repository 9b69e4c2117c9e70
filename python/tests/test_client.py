"""The sea_client package against a real sead --sim: the daemon's description, setpoints
seen in telemetry, telemetry as numpy views of shared memory, the errors as exceptions with
the Rust client's messages, the cycle's file descriptor for select and asyncio, restart
detection, and the package's agreement with the C header it binds."""

import asyncio
import ctypes
import math
import os
import re
import select
import typing

import numpy as np
import pytest

import sea_client
from sea_client import _native, errors

from conftest import REPO, wait_for

EM = 0


def test_the_client_describes_the_daemon(sim):
    with sim.connect() as c:
        assert c.instance == "sim"
        assert c.actuator_names == ["em", "hydro"]
        assert c.index("hydro") == 1
        assert c.period == pytest.approx(0.001)
        assert c.motion("em") == "linear"
        assert c.daemon_pid == sim.process.pid
        assert c.daemon_epoch != 0
        assert c.client_id >> 32 == os.getpid(), "the id's upper half is the process id"
        assert c.claimed == frozenset()
        with pytest.raises(sea_client.InvalidArgument, match="no actuator 'knee'"):
            c.index("knee")


def test_a_force_setpoint_shows_in_the_telemetry_views(sim):
    with sim.connect() as c:
        c.claim("em")
        assert c.claimed == {EM}
        c.enable("em")
        t = wait_for(
            c,
            lambda t: t.state(EM) == "enabled" and t.actuators["desired_force"][EM] == 10.0,
            "em enabled at 10 N",
            setpoint=lambda c: c.set_force(EM, 10.0),
        )
        assert t.actuators["owner_client_id"][EM] == c.client_id
        assert t.actuators.shape == (2,), "only the configured actuators"
        assert t.actuators["desired_force"].dtype == np.float64
        # The emulated EM actuator on its fixed load follows within a few newtons.
        t = wait_for(
            c,
            lambda t: abs(t.actuators["measured_force"][EM] - 10.0) < 2.0,
            "em's measured force near 10 N",
            setpoint=lambda c: c.set_force(EM, 10.0),
        )
        assert t.state(1) == "ready", "hydro was never touched"


def _mapping_of(address):
    """The /proc/self/maps line whose range holds address."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            start, end = (int(x, 16) for x in line.split()[0].split("-"))
            if start <= address < end:
                return line
    return None


def test_telemetry_is_a_read_only_view_of_the_daemons_shared_memory(sim):
    with sim.connect() as c:
        view = None
        while view is None:
            c.wait_cycle(0.1)
            view = c.telemetry(view=True)
        address = view.frame.ctypes.data
        line = _mapping_of(address)
        # The frame's bytes are in a file mapping under the IPC root (iceoryx2's shared
        # memory), not in a buffer of this process: nothing was copied.
        assert line is not None and sim.env["SEA_IPC_ROOT"] in line, line
        assert not view.frame.flags.writeable
        with pytest.raises(ValueError):
            view.actuators["desired_force"][EM] = 1.0
        # A field is a strided view into the frame, not a copy.
        forces = view.actuators["measured_force"]
        assert np.shares_memory(forces, view.frame)
        assert view.valid
        kept = view.copy()
        assert not np.shares_memory(kept.frame, view.frame)
        sequence = kept.sequence
        newer = None
        while newer is None:
            c.wait_cycle(0.1)
            newer = c.telemetry()
        assert not view.valid, "a newer telemetry() call supersedes the views"
        with pytest.raises(sea_client.InvalidArgument, match="superseded"):
            view.sequence
        assert kept.valid and kept.sequence == sequence, "the copy keeps its frame"
        assert newer.sequence > sequence


def test_a_default_frame_is_a_copy_that_outlives_the_next_call_and_a_reconnect(sim):
    with sim.connect() as c:
        t = wait_for(c, lambda t: True, "a frame")
        line = _mapping_of(t.frame.ctypes.data)
        assert line is None or sim.env["SEA_IPC_ROOT"] not in line, "not in shared memory"
        fresh = None
        while fresh is None:
            c.wait_cycle(0.1)
            fresh = c.telemetry()
        assert fresh.valid and fresh.frame.flags.writeable, "a copy of its own"
        sequence = fresh.sequence
        c.reconnect()
        while c.telemetry() is None:
            c.wait_cycle(0.1)
        # Still readable after the ports it came from are gone.
        assert fresh.sequence == sequence
        assert fresh.actuators["state"].tolist() == [2, 2]


def test_a_client_refuses_other_threads(sim):
    import threading

    with sim.connect() as c:
        errors_seen = []

        def other():
            for call in (lambda: c.claim("em"), c.telemetry, lambda: c.wait_cycle(0.01)):
                try:
                    call()
                except sea_client.InvalidArgument as e:
                    errors_seen.append(str(e))

        thread = threading.Thread(target=other)
        thread.start()
        thread.join()
        assert len(errors_seen) == 3, errors_seen
        assert all("another thread" in e for e in errors_seen)
        assert c.claimed == frozenset(), "nothing was claimed from the other thread"
        c.claim("em")  # the connecting thread still can


def test_close_does_not_wait_for_a_daemon_that_is_gone(sim):
    import time

    c = sim.connect()  # 5 s control timeout
    c.claim("em")
    sim.kill_hard()
    start = time.monotonic()
    c.close()
    # A release asked of a dead daemon would wait out the 5 s timeout (twice, with its
    # reconnection); the Rust client's drop does not ask, and neither does close().
    assert time.monotonic() - start < 2.5
    sim.start()  # for the fixture's teardown


def test_the_dtype_is_the_librarys_layout_of_the_contract():
    assert sea_client.FRAME_DTYPE.itemsize > 64 * sea_client.ACTUATOR_DTYPE.itemsize
    assert sea_client.ACTUATOR_DTYPE.itemsize == 160, "ActuatorTelemetry is 160 bytes"
    assert sea_client.MAX_ACTUATORS == 64
    names = sea_client.ACTUATOR_DTYPE.names
    assert names[0] == "measured_force" and "rejected_setpoints" in names
    assert sea_client.FRAME_DTYPE["timing"].names[0] == "cycle"


def test_a_claim_conflict_raises_refused_naming_the_owner(sim):
    with sim.connect() as owner, sim.connect() as other:
        owner.claim("em")
        with pytest.raises(sea_client.Refused) as refused:
            other.claim(["em", "hydro"])
        e = refused.value
        assert isinstance(e, sea_client.SeaError)
        assert e.kind == "refused"
        assert e.result == "OwnedByOtherClient"
        assert e.actuator == EM
        assert e.owner_client_id == owner.client_id
        assert e.owner_pid == os.getpid()
        assert f"{owner.client_id:#x}" in str(e)
        assert "release it there or stop that process" in e.message
        # All or none: hydro was not taken either.
        other.claim("hydro")
        assert other.claimed == {1}


def test_bad_setpoints_raise_invalid_input_and_send_nothing(sim):
    with sim.connect() as c:
        c.claim("em")
        c.enable("em")
        before = wait_for(c, lambda t: True, "a frame").actuators["rejected_setpoints"][EM]
        for stage, text in [
            (lambda: c.set_force(EM, math.nan), "force = NaN N"),
            (lambda: c.set_impedance(EM, 0.0, stiffness=-5.0, damping=0.0), "kp = -5 N/m"),
        ]:
            stage()
            with pytest.raises(sea_client.InvalidInput, match=re.escape(text)) as e:
                c.publish()
            assert isinstance(e.value, ValueError)
        c.set_setpoint_bounds(EM, force_max=100.0)
        c.set_force(EM, 150.0)
        with pytest.raises(sea_client.InvalidInput, match="allowed ±100 N"):
            c.publish()
        t = wait_for(c, lambda t: True, "a frame", setpoint=lambda c: c.set_force(EM, 1.0))
        assert t.actuators["rejected_setpoints"][EM] == before, "nothing bad reached the daemon"
        with pytest.raises(sea_client.InvalidInput, match="kp"):
            c.set_gains("em", kp=-1.0)


def test_no_daemon_and_bad_names_are_clear_errors(sim):
    with pytest.raises(sea_client.DaemonAbsent) as e:
        sea_client.Client("absent")
    assert isinstance(e.value, ConnectionError)
    assert 'sead instance "absent" is not running' in str(e.value)
    with pytest.raises(sea_client.InvalidInstance, match="1-32 characters"):
        sea_client.Client("no/such")
    with pytest.raises(sea_client.InvalidArgument):
        sea_client.Client("sim", timeout=math.inf)


def test_the_cycle_fd_works_with_select_and_asyncio(sim):
    with sim.connect() as c:
        readable, _, _ = select.select([c], [], [], 5.0)
        assert readable == [c], "the cycle event makes the fd readable"
        assert c.take_cycle_events()

        async def two_cycles():
            await asyncio.wait_for(c.cycle(), 5.0)
            await asyncio.wait_for(c.cycle(), 5.0)
            return c.telemetry()

        t = asyncio.run(two_cycles())
        assert t is not None and t.sequence > 0


def test_a_restarted_daemon_is_detected_and_claims_start_over(sim):
    c = sim.connect()
    c.claim("em")
    old_epoch = c.daemon_epoch
    sim.kill_hard()
    sim.start()
    noticed = None
    for _ in range(600):
        try:
            c.wait_cycle(0.1)
            c.telemetry()
            c.refresh_info()
        except (sea_client.DaemonRestarted, sea_client.Timeout) as e:
            noticed = e
            break
    assert noticed is not None, "the restart was never noticed"
    assert c.daemon_epoch != old_epoch
    assert c.claimed == frozenset(), "claims died with the old run"
    c.claim("em")
    c.close()


def test_close_releases_and_a_closed_client_refuses(sim):
    c = sim.connect()
    c.claim("em")
    c.close()
    with pytest.raises(sea_client.InvalidArgument, match="closed"):
        c.claim("em")
    with sim.connect() as other:
        other.claim("em")


def test_every_status_of_the_library_has_its_exception_class():
    names = _native.status_names()
    assert names[0] == "ok"
    assert set(errors.BY_CODE) == set(names) - {0}
    for code, cls in errors.BY_CODE.items():
        assert issubclass(cls, sea_client.SeaError)
        assert cls.kind == names[code]
        assert cls.__doc__, f"{cls.__name__} has a docstring"


# What each C type of the header is in ctypes.
C_TYPES = {
    "SeaStatus": ctypes.c_int,
    "SeaClient *": ctypes.c_void_p,
    "const SeaClient *": ctypes.c_void_p,
    "SeaClient **": ctypes.POINTER(ctypes.c_void_p),
    "const char *": ctypes.c_char_p,
    "uint64_t": ctypes.c_uint64,
    "uint32_t": ctypes.c_uint32,
    "uint8_t": ctypes.c_uint8,
    "int": ctypes.c_int,
    "double": ctypes.c_double,
    "bool": ctypes.c_bool,
    "bool *": ctypes.POINTER(ctypes.c_bool),
    "void": None,
    "SeaRefusal *": ctypes.POINTER(_native.SeaRefusal),
    "const SeaSetpointBounds *": ctypes.POINTER(_native.SeaSetpointBounds),
    "const SeaTelemetryFrame **": ctypes.POINTER(ctypes.c_void_p),
}


def _ctype(declaration, named):
    """The ctypes type of a C return type, or of a parameter (``named``: drop its name)."""
    # The header spells its types `enum SeaStatus`, `struct SeaClient`.
    tokens = [t for t in re.findall(r"\w+|\*", declaration) if t not in ("enum", "struct")]
    if named:
        tokens = tokens[:-1]
    key = " ".join(tokens).replace("* *", "**")
    assert key in C_TYPES, f"unmapped C type {key!r} in {declaration!r}"
    return C_TYPES[key]


def test_the_bindings_declare_every_header_function_with_its_types():
    header = (REPO / "client-c" / "include" / "sea_client.h").read_text()
    declared = {}
    for match in re.finditer(r"^([A-Za-z_][\w \*]*?)\b(sea_\w+)\((.*?)\);", header, re.M | re.S):
        params = match.group(3).strip()
        params = [] if params == "void" else [p.strip() for p in params.split(",")]
        declared[match.group(2)] = (
            _ctype(match.group(1), named=False),
            [_ctype(p, named=True) for p in params],
        )
    assert len(declared) >= 30
    assert set(_native.PROTOTYPES) == set(declared), "bound and declared functions differ"
    for name, (restype, argtypes) in _native.PROTOTYPES.items():
        assert (restype, argtypes) == declared[name], name
    assert sea_client.CONTRACT_VERSION == _native.lib.sea_contract_version()


def test_the_public_api_is_typed_and_documented():
    for name in ["claim", "telemetry", "wait_cycle", "set_impedance", "publish", "fileno"]:
        method = getattr(sea_client.Client, name)
        assert method.__doc__
        assert "return" in typing.get_type_hints(method)
    assert (REPO / "python" / "sea_client" / "py.typed").exists()


def test_the_example_runs_a_1_khz_impedance_loop_and_releases(sim):
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / "impedance_loop.py"),
         "--instance", "sim", "--actuator", "em", "--seconds", "1", "--json"],
        env=sim.env, capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["period_s"] == pytest.approx(0.001)
    # A cycle is a frame received and answered. On a loaded two-core machine wake-ups merge,
    # so the bound is a tenth of the periods: it fails on a loop that does not run, not on a
    # slow host (the latency bench measures the rate).
    assert summary["cycles"] >= 100, summary
    assert summary["receive_us"]["n"] == summary["cycles"]
    with sim.connect() as c:
        t = wait_for(c, lambda t: t.actuators["owner_client_id"][EM] == 0, "em released")
        assert t.state(EM) != "enabled"


def test_gains_are_set_or_refused_naming_the_gain(sim):
    with sim.connect() as c:
        c.claim("em")
        # sim-robot.toml's own design: accepted.
        c.set_gains("em", kp=16.0, kd=0.16, feedforward=1.0)
        with pytest.raises(sea_client.Refused) as e:
            c.set_gains("em", kp=1e9)
        assert e.value.result == "InvalidGains"
        assert "AboveMax(Kp)" in e.value.message
        with pytest.raises(sea_client.Refused, match="NotOwner"):
            c.set_gains("hydro", kp=1.0)


def test_a_killed_client_s_actuator_goes_safe(sim):
    import signal
    import subprocess
    import sys

    holder = subprocess.Popen(
        [sys.executable, "-c", """
import sea_client
with sea_client.Client("sim", timeout=5.0) as c:
    c.claim("em")
    c.enable("em")
    while True:
        c.wait_cycle(0.1)
        c.telemetry()
        c.set_force("em", 5.0)
        c.publish()
"""],
        env=sim.env,
    )
    try:
        with sim.connect() as watcher:
            held = wait_for(
                watcher,
                lambda t: t.state(EM) == "enabled" and t.actuators["desired_force"][EM] == 5.0,
                "em held at 5 N by the other process",
            )
            owner = int(held.actuators["owner_client_id"][EM])
            assert owner >> 32 == holder.pid
            holder.send_signal(signal.SIGKILL)  # no release, no disable
            holder.wait()
            t = wait_for(
                watcher,
                lambda t: t.actuators["owner_client_id"][EM] == 0 and t.state(EM) != "enabled",
                "em safe after its owner died",
            )
            assert t.actuators["desired_force"][EM] == 0.0
            assert "client_lost" in t.faults(EM), t.faults(EM)
            assert sea_client.FAULT_NAMES[1 << 11] == "client_lost"
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()
