"""The `.pyi` stubs describe exactly what the compiled module has: names, signatures, classes."""

import inspect
import subprocess
import sys
import tempfile

import kfc
import kfc._kfc as native


def test_mypy_stubtest_finds_the_stubs_consistent_with_the_module():
    # From a directory outside the checkout, so the installed package (stub beside the compiled
    # module) is the one checked. mypy is a test requirement (scripts/test installs it).
    with tempfile.TemporaryDirectory() as cwd:
        out = subprocess.run(
            [sys.executable, "-m", "mypy.stubtest", "kfc._kfc"], cwd=cwd, capture_output=True, text=True
        )
    assert out.returncode == 0, out.stdout + out.stderr


def test_package_exports_the_module():
    assert set(kfc.__all__) == {
        n for n in dir(native) if not inspect.ismodule(getattr(native, n)) and (not n.startswith("_") or n == "__version__")
    }
