"""The pytest fixture: a real ``sead --sim`` (the workspace's build, or ``$SEAD_BIN``) in an
IPC root of its own, on examples/sim-robot.toml with a 0.5 s setpoint timeout (as the Rust
end-to-end fixture: a test process descheduled 50 ms on a loaded machine must not fault an
actuator for a reason that is not the test's)."""

import gc
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

import sea_client

REPO = Path(__file__).resolve().parents[2]
#: Bound on every wait (start-up, states); waits end as soon as their condition holds.
PATIENCE = 60.0


def sead_binary() -> Path:
    path = Path(os.environ.get("SEAD_BIN", REPO / "target" / "debug" / "sead"))
    if not path.is_file():
        raise RuntimeError(f"{path} is absent: cargo build -p sead (or set SEAD_BIN)")
    return path


class Sim:
    """One sead --sim process; ``restart()`` replaces it with a new run in the same root."""

    def __init__(self, root: Path):
        self.root = root
        self.robot = root / "sim-robot.toml"
        text = (REPO / "examples" / "sim-robot.toml").read_text()
        patched = text.replace(
            "  [actuator.load]", "  [actuator.timeouts]\n  setpoint_stale_s = 0.5\n\n  [actuator.load]"
        )
        assert patched.count("setpoint_stale_s") == 2, "both actuators got the timeout"
        self.robot.write_text(patched)
        self.env = dict(os.environ, SEA_IPC_ROOT=str(root / "ipc"), SEA_IPC_PREFIX=f"py{os.getpid()}_")
        (root / "ipc").mkdir()
        self.process = None
        self.starts = 0
        self.start()

    def start(self):
        self.starts += 1
        self.log = self.root / f"sead-{self.starts}.log"
        with open(self.log, "wb") as log:
            self.process = subprocess.Popen(
                [str(sead_binary()), "--sim", "--config", str(self.robot)],
                env=self.env, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
            )
        self.wait_ready()

    def connect(self, **kwargs) -> sea_client.Client:
        """A client of this daemon, retrying while it starts."""
        os.environ["SEA_IPC_ROOT"] = self.env["SEA_IPC_ROOT"]
        os.environ["SEA_IPC_PREFIX"] = self.env["SEA_IPC_PREFIX"]
        deadline = time.monotonic() + PATIENCE
        while True:
            try:
                return sea_client.Client("sim", timeout=5.0, **kwargs)
            except (sea_client.DaemonAbsent, sea_client.DaemonStarting):
                if self.process.poll() is not None:
                    raise RuntimeError(f"sead exited: {self.log.read_text()}")
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)

    def wait_ready(self):
        with self.connect() as c:
            wait_for(c, lambda t: all(t.state(i) == "ready" for i in range(2)), "both ready")

    def kill_hard(self):
        self.process.send_signal(signal.SIGKILL)
        self.process.wait()

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
                raise RuntimeError("sead did not exit within 20 s of SIGTERM")


def wait_for(client, condition, what, setpoint=None):
    """Reads telemetry (staging and publishing ``setpoint(client)`` every cycle when given)
    until ``condition(t)`` holds; returns that frame (a copy). Fails after PATIENCE."""
    deadline = time.monotonic() + PATIENCE
    last = None
    while time.monotonic() < deadline:
        if setpoint is not None:
            setpoint(client)
            client.publish()
        client.wait_cycle(0.1)
        t = client.telemetry()
        if t is None:
            continue
        if condition(t):
            return t.copy()
        last = t.copy()
    raise AssertionError(f"{what}: not seen within {PATIENCE} s; last frame {last and last.actuators}")


@pytest.fixture
def sim():
    # A short path of its own: iceoryx2's event sockets live under the root, and a Unix
    # socket's path is limited to 108 bytes (pytest's tmp_path is longer).
    root = Path(tempfile.mkdtemp(prefix="sea-py-"))
    s = Sim(root)
    try:
        yield s
    finally:
        # Clients the test left to the garbage collector (held by a traceback, say) close
        # before their daemon and root go.
        gc.collect()
        s.stop()
        shutil.rmtree(root, ignore_errors=True)
