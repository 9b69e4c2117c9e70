"""The errors of sea-client as Python exceptions: one class per kind of the C API's
SeaStatus (the Rust client's ConnectError and ClientError), each carrying the Rust client's
own message."""

from __future__ import annotations

import ctypes

from . import _native


class SeaError(Exception):
    """A failed call. ``kind`` is the stable name of the error ("daemon_absent"), ``message``
    the Rust client's text: what happened and what to do."""

    kind = "error"

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


class InvalidArgument(SeaError, ValueError):
    """An argument refused before anything was done (an index ≥ 64, a null pointer)."""

    kind = "invalid_argument"


class InvalidInstance(SeaError, ValueError):
    """The instance name is not 1–32 characters of ``[A-Za-z0-9_.-]``."""

    kind = "invalid_instance"


class DaemonAbsent(SeaError, ConnectionError):
    """No daemon serves the instance."""

    kind = "daemon_absent"


class DaemonStarting(SeaError, ConnectionError):
    """The daemon is starting or did not answer the handshake in time: retry."""

    kind = "daemon_starting"


class VersionMismatch(SeaError):
    """The daemon speaks another contract version."""

    kind = "version_mismatch"


class Refused(SeaError):
    """The daemon refused the request.

    ``result`` names its ControlResult ("OwnedByOtherClient"); ``actuator`` is the actuator
    concerned (None: none); ``owner_client_id`` and ``owner_pid`` name the owner for
    OwnedByOtherClient; ``waiting_for`` holds the fault bits a Faulted request waits for."""

    kind = "refused"

    def __init__(self, message: str, refusal: _native.SeaRefusal):
        super().__init__(message)
        self.result = _native.lib.sea_control_result_name(refusal.result).decode()
        self.actuator = None if refusal.actuator == 0xFFFF_FFFF else refusal.actuator
        self.owner_client_id = refusal.owner_client_id
        self.owner_pid = refusal.owner_pid
        self.waiting_for = refusal.waiting_for


class Timeout(SeaError, TimeoutError):
    """The daemon did not answer in time."""

    kind = "timeout"


class DaemonRestarted(SeaError):
    """The daemon restarted: the client reconnected, every claim is gone and the actuators
    are in their safe state; claim again."""

    kind = "daemon_restarted"


class Disconnected(SeaError, ConnectionError):
    """The daemon went away and could not be reached again."""

    kind = "disconnected"


class DaemonGone(SeaError, ConnectionError):
    """The daemon's process is gone: nothing it commanded is held any more."""

    kind = "daemon_gone"


class NoTelemetry(SeaError):
    """The daemon's process lives but publishes no telemetry (its RT loop is stalled)."""

    kind = "no_telemetry"


class InvalidInput(SeaError, ValueError):
    """A setpoint or gain out of range or not finite: nothing was sent."""

    kind = "invalid_input"


class BadResponse(SeaError):
    """A malformed or unsigned answer from the daemon."""

    kind = "bad_response"


class IpcError(SeaError, OSError):
    """iceoryx2 failed (permissions, a foreign root directory)."""

    kind = "ipc"


#: The exception class of each status code of the library.
BY_CODE: dict[int, type[SeaError]] = {}
_CLASSES = {
    cls.kind: cls
    for cls in (
        InvalidArgument,
        InvalidInstance,
        DaemonAbsent,
        DaemonStarting,
        VersionMismatch,
        Refused,
        Timeout,
        DaemonRestarted,
        Disconnected,
        DaemonGone,
        NoTelemetry,
        InvalidInput,
        BadResponse,
        IpcError,
    )
}
for _code, _name in _native.status_names().items():
    if _code == 0:
        continue
    if _name not in _CLASSES:
        raise ImportError(f"libseaclient has an error kind {_name!r} this package does not know")
    BY_CODE[_code] = _CLASSES[_name]


def check(status: int) -> None:
    """Raises the exception of a failed call's status (with the thread's last message)."""
    if status == 0:
        return
    message = _native.lib.sea_last_error_message().decode()
    cls = BY_CODE.get(status)
    if cls is None:
        raise SeaError(f"status {status}: {message}")
    if cls is Refused:
        refusal = _native.SeaRefusal()
        _native.lib.sea_last_refusal(ctypes.byref(refusal))
        raise Refused(message, refusal)
    raise cls(message)
