"""Shared fixtures: the repository root, the `kfc` CLI binary, the tracks directory."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def kfc_cli():
    """A function running the `kfc` CLI with arguments, returning its stdout (the binary from
    $KFC_BIN, else built with cargo from this checkout)."""
    binary = os.environ.get("KFC_BIN")
    if not binary:
        subprocess.run(["cargo", "build", "-q", "-p", "kfc-cli"], cwd=ROOT, check=True)
        target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
        binary = str(pathlib.Path(target) / "debug" / "kfc")

    def run(*args):
        out = subprocess.run([binary, *args], cwd=ROOT, check=True, capture_output=True, text=True)
        return out.stdout

    return run


@pytest.fixture(scope="session")
def tracks_dir():
    """The F1tenth tracks ($KFC_TRACKS_DIR or ../shared/tracks), or None when absent."""
    d = os.environ.get("KFC_TRACKS_DIR") or str(ROOT.parent / "shared" / "tracks")
    return d if pathlib.Path(d).is_dir() else None
