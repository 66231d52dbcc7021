"""The project's programs for the tests that run them: ``binary("kfc-car")``."""

import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[3]
PACKAGES = ("kfc-car", "kfc-bridge-sim", "kfc-ros2-bridge")


def binary(name: str) -> str:
    """``target/release/<name>`` or ``target/debug/<name>`` (the newer where both exist), the
    car's programs built (debug) when it is missing."""
    found = [ROOT / "target" / p / name for p in ("release", "debug") if (ROOT / "target" / p / name).exists()]
    if not found:
        packages = [arg for p in PACKAGES for arg in ("-p", p)]
        subprocess.run(["cargo", "build", *packages, "--bins"], cwd=ROOT, check=True)
        found = [ROOT / "target" / "debug" / name]
    return str(max(found, key=lambda p: p.stat().st_mtime))
