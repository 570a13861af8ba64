"""Shared fixtures: the repository's root, the `primo` binary the bindings are compared with,
and a planner over the shipped library."""

import json
import os
import subprocess
from pathlib import Path

import pytest

import primo

ROOT = Path(__file__).resolve().parents[2]


def binary() -> Path:
    """The command line to compare with: $PRIMO_BIN, else cargo's release build."""
    if "PRIMO_BIN" in os.environ:
        return Path(os.environ["PRIMO_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    return target / "release" / "primo"


def run_cli(*args, cwd=ROOT):
    """Runs `primo ARGS --json`: (exit status, the JSON document)."""
    p = subprocess.run(
        [str(binary()), *map(str, args), "--json"], cwd=cwd, capture_output=True, text=True
    )
    return p.returncode, (json.loads(p.stdout) if p.stdout.strip() else None)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def cli():
    if not binary().exists():
        pytest.fail(f"{binary()} is missing: build it (cargo build --release) or set PRIMO_BIN")
    return run_cli


@pytest.fixture(scope="session")
def library():
    return primo.Library.load(ROOT / "library")


@pytest.fixture(scope="session")
def planner(library):
    return primo.Planner(library)
