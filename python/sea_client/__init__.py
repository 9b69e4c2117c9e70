"""sea-client for Python: higher-level controllers on sead.

Connect to a running sead (``sead --sim`` for the emulator), claim actuators, enable their
force loops, send force or impedance setpoints every cycle and read telemetry as numpy views
of the daemon's shared memory::

    import sea_client

    with sea_client.Client("sim") as sea:
        em = sea.index("em")
        sea.claim(em)
        sea.enable(em)
        while True:
            if not sea.wait_cycle(0.01):
                continue
            t = sea.telemetry()            # a copy; telemetry(view=True): no copy
            if t is None:
                continue
            x = t.actuators["load_position"][em]
            sea.set_impedance(em, position=0.0, stiffness=2000.0, damping=20.0)
            sea.publish()

The package is a thin layer over libseaclient, the C API of the Rust ``sea-client``: the
contract (layouts, versions, signatures), ownership and safety rules, the checks and the
error messages are the Rust client's. Units are SI: N, m, s (rotary actuators: N·m, rad).
A client belongs to the thread that connected it: calls from another thread raise
:class:`InvalidArgument` (connect one client per thread).
"""

from __future__ import annotations

import asyncio
import ctypes
import math
import operator
import os
import threading
from typing import Iterable, Optional, Union

import numpy as np

from . import _native
from .errors import (
    BadResponse,
    DaemonAbsent,
    DaemonGone,
    DaemonRestarted,
    DaemonStarting,
    Disconnected,
    InvalidArgument,
    InvalidInput,
    InvalidInstance,
    IpcError,
    NoTelemetry,
    Refused,
    SeaError,
    Timeout,
    VersionMismatch,
    check,
)

__all__ = [
    "Client",
    "Telemetry",
    "ACTUATOR_DTYPE",
    "FRAME_DTYPE",
    "MAX_ACTUATORS",
    "CONTRACT_VERSION",
    "FAULT_NAMES",
    "SeaError",
    "InvalidArgument",
    "InvalidInstance",
    "DaemonAbsent",
    "DaemonStarting",
    "VersionMismatch",
    "Refused",
    "Timeout",
    "DaemonRestarted",
    "Disconnected",
    "DaemonGone",
    "NoTelemetry",
    "InvalidInput",
    "BadResponse",
    "IpcError",
]

#: numpy dtype of one telemetry frame (header, ``timing``, ``actuators``), laid out as the
#: daemon's shared memory (computed by the library from the Rust definitions).
FRAME_DTYPE: np.dtype = _native.FRAME_DTYPE
#: numpy dtype of one actuator's telemetry entry.
ACTUATOR_DTYPE: np.dtype = _native.ACTUATOR_DTYPE
#: Actuator slots in every frame.
MAX_ACTUATORS: int = _native.MAX_ACTUATORS
#: The contract version the library speaks.
CONTRACT_VERSION: int = _native.lib.sea_contract_version()

#: Fault bits of telemetry's ``faults`` and ``active_faults`` fields, by value, with the
#: names ``sea status`` prints ("client_lost").
FAULT_NAMES: dict = _native.fault_names()

#: Actuator states in telemetry's ``state`` field.
STATE_NAMES = {0: "off", 1: "bringing_up", 2: "ready", 3: "enabled", 4: "fault"}

Actuators = Union[int, str, Iterable[Union[int, str]]]


def _ns(seconds: float) -> int:
    if not (0.0 <= seconds < 2**64 / 1e9):
        raise InvalidArgument(
            f"a duration of {seconds!r} s: use a number from 0 to {2**64 // 10**9} s"
        )
    return int(seconds * 1e9)


class _Handle:
    """Owns the native client; frees it (releasing what it holds) when the last reference
    goes: the client and every telemetry view keep it."""

    def __init__(self, pointer: ctypes.c_void_p):
        self.pointer = pointer

    def __del__(self, free=_native.lib.sea_client_free):
        # `free` bound at definition: module globals may be gone at interpreter exit.
        if self.pointer:
            free(self.pointer)
            self.pointer = None


class Telemetry:
    """One telemetry frame.

    ``frame`` is a 0-d numpy structured array of :data:`FRAME_DTYPE`; ``actuators`` the
    configured actuators' entries (shape ``(actuator_count,)``, :data:`ACTUATOR_DTYPE`), so
    ``t.actuators["measured_force"]`` is a float64 array of every actuator's force (a
    strided view into ``frame``).

    :meth:`Client.telemetry` gives a frame of its own: one copy of the whole frame out of
    shared memory (10 KiB, a memcpy), after which every field is a view of that copy and
    the frame stays valid for as long as it is kept. ``Client.telemetry(view=True)`` copies
    nothing: ``frame`` then views the daemon's shared memory itself, read-only, and is valid
    only until the next ``telemetry()`` call, ``reconnect()`` or a ``DaemonRestarted``
    (``valid`` says; its accessors raise once it is not, but an array taken from it earlier
    would read reused or unmapped memory, which can crash the process).
    """

    __slots__ = ("frame", "actuators", "_generation", "_client")

    def __init__(self, frame: np.ndarray, client: Optional["Client"], generation: int):
        self.frame = frame
        count = int(frame["actuator_count"])
        self.actuators = frame["actuators"][:count]
        self._client = client
        self._generation = generation

    @property
    def valid(self) -> bool:
        """Whether the frame still holds its data (always, for a copy)."""
        return self._client is None or self._client._generation == self._generation

    def _field(self, name: str):
        if not self.valid:
            raise InvalidArgument(
                "this telemetry view was superseded by a newer telemetry() call or a "
                "reconnection: read views before the next call, or use a copy"
            )
        return self.frame[name]

    @property
    def sequence(self) -> int:
        """The frame's cycle number."""
        return int(self._field("sequence"))

    @property
    def timestamp_ns(self) -> int:
        """When it was published, CLOCK_MONOTONIC ns (``time.monotonic_ns()``'s clock)."""
        return int(self._field("timestamp_ns"))

    @property
    def daemon_epoch(self) -> int:
        """The daemon run that published it."""
        return int(self._field("daemon_epoch"))

    @property
    def timing(self) -> np.ndarray:
        """The loop timing (a structured array: ``cycle``, ``wake_latency_ns``, …)."""
        return self._field("timing")

    def state(self, actuator: int) -> str:
        """Actuator ``actuator``'s state: off, bringing_up, ready, enabled or fault."""
        states = self._field("actuators")["state"]
        return STATE_NAMES.get(int(states[actuator]), "unknown")

    def faults(self, actuator: int) -> list[str]:
        """The names of actuator ``actuator``'s latched faults (``sea clear`` clears them)."""
        bits = int(self._field("actuators")["faults"][actuator])
        return [name for bit, name in FAULT_NAMES.items() if bits & bit]

    def active_faults(self, actuator: int) -> list[str]:
        """The names of the faults whose cause persists (a clear waits for them)."""
        bits = int(self._field("actuators")["active_faults"][actuator])
        return [name for bit, name in FAULT_NAMES.items() if bits & bit]

    def copy(self) -> "Telemetry":
        """A frame of its own, valid for as long as it is kept."""
        self._field("sequence")  # raises for a superseded view
        return Telemetry(self.frame.copy(), None, self._generation)


class Client:
    """A connection to one sead instance: claims, control requests, setpoints, telemetry and
    the cycle event.

    ``instance`` defaults to ``$SEA_INSTANCE``, else ``"sim"``; the IPC root and prefix come
    from ``SEA_IPC_ROOT`` and ``SEA_IPC_PREFIX`` as for the ``sea`` CLI. ``timeout`` (s)
    bounds each control answer. Raises :class:`DaemonAbsent`, :class:`DaemonStarting`,
    :class:`VersionMismatch`, :class:`InvalidInstance` or :class:`IpcError`.

    :meth:`close` (or leaving a ``with`` block) releases what the client holds; the daemon
    puts those actuators in their safe state. So does the daemon when the process dies.
    """

    def __init__(self, instance: Optional[str] = None, timeout: float = 1.0):
        if instance is None:
            instance = os.environ.get("SEA_INSTANCE") or "sim"
        if "\0" in instance:
            raise InvalidInstance(
                f"invalid instance name {instance!r}: use 1-32 characters of A-Z a-z 0-9 _ . -"
            )
        if not timeout > 0.0:
            raise InvalidArgument(f"a timeout of {timeout!r} s: use a number > 0")
        pointer = ctypes.c_void_p()
        check(_native.lib.sea_connect(instance.encode(), _ns(timeout), ctypes.byref(pointer)))
        self._handle: Optional[_Handle] = _Handle(pointer)
        self._generation = 0
        self._thread = threading.get_ident()

    # The connection.

    def _check_thread(self) -> None:
        if threading.get_ident() != self._thread:
            raise InvalidArgument(
                "this client was connected on another thread: use it only there (its "
                "shared-memory ports belong to one thread); connect one client per thread"
            )

    def _ptr(self) -> ctypes.c_void_p:
        if self._handle is None:
            raise InvalidArgument("the client is closed")
        self._check_thread()
        return self._handle.pointer

    def close(self) -> None:
        """Releases what the client holds (the daemon makes it safe) and disconnects, as the
        Rust client's drop does: a daemon that is gone holds nothing and is not asked.
        Telemetry views (``view=True``) keep the shared memory mapped until they are gone."""
        if self._handle is not None:
            p = self._handle.pointer
            claimed = _native.lib.sea_claimed(p)
            if claimed and not _native.lib.sea_daemon_gone(p):
                # Best effort: a failure here leaves it to the daemon (client lost → safe).
                _native.lib.sea_release(p, claimed)
            self._handle = None

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def reconnect(self) -> None:
        """Opens the daemon's services again and repeats the handshake (after a restart)."""
        self._generation += 1
        check(_native.lib.sea_reconnect(self._ptr()))

    def refresh_info(self) -> None:
        """Asks the daemon for its current description (owners, degraded flags)."""
        check(_native.lib.sea_refresh_info(self._ptr()))

    # What the daemon said about itself (as of the last answer).

    @property
    def instance(self) -> str:
        """The instance name."""
        return _native.lib.sea_instance_name(self._ptr()).decode()

    @property
    def actuator_count(self) -> int:
        """How many actuators the daemon runs."""
        return _native.lib.sea_actuator_count(self._ptr())

    @property
    def actuator_names(self) -> list[str]:
        """The actuators' names, by index."""
        p = self._ptr()
        return [
            _native.lib.sea_actuator_name(p, i).decode() for i in range(self.actuator_count)
        ]

    def motion(self, actuator: Union[int, str]) -> str:
        """``"linear"`` (N, m) or ``"rotary"`` (N·m, rad)."""
        code = _native.lib.sea_actuator_motion(self._ptr(), self.index(actuator))
        return {1: "linear", 2: "rotary"}.get(code, "none")

    def owner(self, actuator: Union[int, str]) -> int:
        """The client id of the actuator's owner (0: none), as of the last answer."""
        return _native.lib.sea_actuator_owner(self._ptr(), self.index(actuator))

    @property
    def period(self) -> float:
        """The daemon's loop period, s."""
        return _native.lib.sea_period_ns(self._ptr()) * 1e-9

    @property
    def daemon_epoch(self) -> int:
        """The daemon run (changes when it restarts)."""
        return _native.lib.sea_daemon_epoch(self._ptr())

    @property
    def daemon_pid(self) -> int:
        """The daemon's process id."""
        return _native.lib.sea_daemon_pid(self._ptr())

    @property
    def client_id(self) -> int:
        """This client's id (the owner id in telemetry and in other clients' refusals)."""
        return _native.lib.sea_client_id(self._ptr())

    @property
    def claimed(self) -> frozenset[int]:
        """The actuators this client holds."""
        bits = _native.lib.sea_claimed(self._ptr())
        return frozenset(i for i in range(MAX_ACTUATORS) if bits >> i & 1)

    def index(self, actuator: Union[int, str]) -> int:
        """The index of an actuator given by index or name."""
        if isinstance(actuator, str):
            names = self.actuator_names
            if actuator not in names:
                raise InvalidArgument(
                    f"no actuator {actuator!r}: {self.instance} has {', '.join(names)}"
                )
            return names.index(actuator)
        try:
            i = operator.index(actuator)
        except TypeError:
            raise InvalidArgument(
                f"actuator {actuator!r}: give its index (an int) or its name"
            ) from None
        if not 0 <= i < MAX_ACTUATORS:
            raise InvalidArgument(f"actuator index {i}: use 0-{MAX_ACTUATORS - 1}")
        return i

    def _mask(self, actuators: Actuators) -> int:
        if isinstance(actuators, (int, str)):
            actuators = [actuators]
        mask = 0
        for a in actuators:
            mask |= 1 << self.index(a)
        return mask

    # Requests (each raises Refused with the daemon's reason, or another SeaError).

    def claim(self, actuators: Actuators) -> None:
        """Becomes the owner of ``actuators`` (index, name or several; all or none).
        Refused (``result == "OwnedByOtherClient"``, with ``owner_client_id`` and
        ``owner_pid``) when another client holds one."""
        check(_native.lib.sea_claim(self._ptr(), self._mask(actuators)))

    def release(self, actuators: Actuators) -> None:
        """Gives ``actuators`` up: the daemon puts them in their safe state."""
        check(_native.lib.sea_release(self._ptr(), self._mask(actuators)))

    def enable(self, actuators: Actuators) -> None:
        """Enables the force loop of owned ``actuators`` at zero force (after publishing zero
        force across two cycles, so the daemon has a fresh setpoint). Send the wanted
        setpoint right after."""
        check(_native.lib.sea_enable(self._ptr(), self._mask(actuators)))

    def disable(self, actuators: Actuators) -> None:
        """Disables the force loop (zero force; the drive stays operational)."""
        check(_native.lib.sea_disable(self._ptr(), self._mask(actuators)))

    def clear_faults(self, actuators: Actuators) -> None:
        """Clears latched faults (refused while a cause persists: ``waiting_for``)."""
        check(_native.lib.sea_clear_faults(self._ptr(), self._mask(actuators)))

    def set_gains(
        self, actuators: Actuators, kp: float, ki: float = 0.0, kd: float = 0.0,
        feedforward: float = 1.0,
    ) -> None:
        """Sets the force-loop gains (checked by the daemon against the configured bounds)."""
        check(
            _native.lib.sea_set_gains(self._ptr(), self._mask(actuators), kp, ki, kd, feedforward)
        )

    # Setpoints: stage per actuator, then publish one frame per cycle.

    def set_force(self, actuator: Union[int, str], force: float) -> None:
        """Stages a force (torque) setpoint, N (N·m), for the next :meth:`publish`."""
        check(_native.lib.sea_stage_force(self._ptr(), self.index(actuator), force))

    def set_impedance(
        self, actuator: Union[int, str], position: float, stiffness: float, damping: float,
        force_ff: float = 0.0, velocity: float = 0.0,
    ) -> None:
        """Stages an impedance setpoint: F = force_ff + stiffness (position − x) +
        damping (velocity − v), in the actuator's units."""
        check(
            _native.lib.sea_stage_impedance(
                self._ptr(), self.index(actuator), force_ff, stiffness, damping, position,
                velocity,
            )
        )

    def set_off(self, actuator: Union[int, str]) -> None:
        """Stages an off setpoint (zero force)."""
        check(_native.lib.sea_stage_off(self._ptr(), self.index(actuator)))

    def publish(self) -> None:
        """Publishes the staged setpoints as one signed frame. A setpoint that is not finite,
        has a negative gain or lies outside :meth:`set_setpoint_bounds` is not sent:
        :class:`InvalidInput` names it (the staged setpoints are dropped)."""
        check(_native.lib.sea_publish(self._ptr()))

    def set_setpoint_bounds(
        self, actuator: Union[int, str], force_max: float = math.inf,
        kp_max: float = math.inf, kd_max: float = math.inf,
        position_min: float = -math.inf, position_max: float = math.inf,
        velocity_max: float = math.inf,
    ) -> None:
        """Sets the bounds :meth:`publish` checks the actuator's setpoints against (the
        robot file's limits; the daemon checks its own again)."""
        big = 1.7976931348623157e308
        bounds = _native.SeaSetpointBounds(
            *(min(max(v, -big), big) for v in (force_max, kp_max, kd_max, position_min,
                                                position_max, velocity_max))
        )
        check(
            _native.lib.sea_set_setpoint_bounds(
                self._ptr(), self.index(actuator), ctypes.byref(bounds)
            )
        )

    # The cycle and telemetry.

    def wait_cycle(self, timeout: float) -> bool:
        """Waits up to ``timeout`` s for the cycle event; whether it came."""
        came = ctypes.c_bool()
        check(_native.lib.sea_wait_cycle(self._ptr(), _ns(timeout), ctypes.byref(came)))
        return came.value

    def fileno(self) -> int:
        """A file descriptor readable when the cycle event arrives (``select``, ``selectors``,
        asyncio's ``add_reader``); then call :meth:`take_cycle_events`. It changes when the
        client reconnects (:meth:`reconnect`, and after a :class:`Timeout` or
        :class:`DaemonRestarted`): register it again after those (``select`` and
        :meth:`cycle` ask for it each time)."""
        return _native.lib.sea_cycle_fd(self._ptr())

    def take_cycle_events(self) -> bool:
        """Takes the cycle events since the last wait without blocking; whether any came."""
        came = ctypes.c_bool()
        check(_native.lib.sea_take_cycle_events(self._ptr(), ctypes.byref(came)))
        return came.value

    async def cycle(self) -> None:
        """Waits (asyncio) until the next cycle event."""
        loop = asyncio.get_running_loop()
        while not self.take_cycle_events():
            ready = loop.create_future()
            fd = self.fileno()
            loop.add_reader(fd, lambda: ready.done() or ready.set_result(None))
            try:
                await ready
            finally:
                loop.remove_reader(fd)

    def telemetry(self, view: bool = False) -> Optional[Telemetry]:
        """The newest telemetry frame, if one came since the last call (else None). A frame
        of a new daemon run raises :class:`DaemonRestarted` (the client has reconnected;
        claim again).

        By default the frame is copied out of shared memory once (a memcpy of 10 KiB) and
        stays valid. ``view=True`` copies nothing: the frame views the daemon's shared
        memory and is valid only until the next call (see :class:`Telemetry`)."""
        handle = self._handle
        if handle is None:
            raise InvalidArgument("the client is closed")
        self._check_thread()
        self._generation += 1
        pointer = ctypes.c_void_p()
        check(_native.lib.sea_telemetry(handle.pointer, ctypes.byref(pointer)))
        if not pointer.value:
            return None
        if not view:
            frame = np.empty((), dtype=FRAME_DTYPE)
            ctypes.memmove(frame.ctypes.data, pointer.value, FRAME_DTYPE.itemsize)
            return Telemetry(frame, None, self._generation)
        memory = (ctypes.c_char * FRAME_DTYPE.itemsize).from_address(pointer.value)
        # The view keeps the native client (and so the mapping) alive.
        memory._sea_handle = handle
        frame = np.frombuffer(memory, dtype=FRAME_DTYPE, count=1).reshape(())
        frame.flags.writeable = False
        return Telemetry(frame, self, self._generation)

    def check_publishing(self, bound: float) -> None:
        """Raises :class:`DaemonGone` (its process is gone) or :class:`NoTelemetry` (it lives
        but is silent) when no telemetry came for ``bound`` s."""
        check(_native.lib.sea_check_publishing(self._ptr(), _ns(bound)))
