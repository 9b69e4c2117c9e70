"""Builds libseaclient with cargo and ships it inside the package (a platform wheel).

SEA_CLIENT_PROFILE=debug builds the dev profile (the tests do: the workspace's debug build
is already there); the default is release. CARGO_TARGET_DIR is honoured; SEA_CLIENT_REPO
names the sead checkout when this directory was copied out of it (python/dev-env does).
"""

import os
import shutil
import subprocess
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
REPO = Path(os.environ.get("SEA_CLIENT_REPO", HERE.parent))


class BuildWithLibrary(build_py):
    """build_py that also builds libseaclient and copies it into the package."""

    def run(self):
        super().run()
        profile = os.environ.get("SEA_CLIENT_PROFILE", "release")
        if profile not in ("release", "debug"):
            raise SystemExit(f"SEA_CLIENT_PROFILE={profile!r}: use release or debug")
        command = ["cargo", "build", "--locked", "-p", "sea-client-c"]
        if profile == "release":
            command.append("--release")
        try:
            subprocess.run(command, cwd=REPO, check=True)
        except FileNotFoundError:
            raise SystemExit("building sea-client needs cargo (https://rustup.rs)") from None
        target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        if not target.is_absolute():
            target = REPO / target
        library = target / profile / "libseaclient.so"
        destination = Path(self.build_lib) / "sea_client" / "libseaclient.so"
        destination.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(library, destination)


class BinaryDistribution(Distribution):
    """The wheel carries a native library: tag it for this platform."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildWithLibrary}, distclass=BinaryDistribution)
