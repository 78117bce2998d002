"""Shared fixtures: the reference scenes, the CLI binary and compare.py."""
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = (ROOT / ".." / "shared").resolve()
REFERENCE = SHARED / "reference"


def load_compare():
    spec = importlib.util.spec_from_file_location("pb_compare", REFERENCE / "compare.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def compare():
    return load_compare()


@pytest.fixture(scope="session")
def cli():
    path = str(Path(os.environ.get("PHOTONBAKE_CLI") or ROOT / "target" / "release" / "photonbake").resolve())
    if not Path(path).exists():
        subprocess.run(["cargo", "build", "--release", "-p", "photonbake-cli"], cwd=ROOT, check=True)
    return path


def bake_cli(cli, scene, out, preset, *extra):
    cmd = [cli, "bake", str(scene), "--out", str(out), "--preset", preset, "--quiet", *extra]
    subprocess.run(cmd, check=True)
    return out
