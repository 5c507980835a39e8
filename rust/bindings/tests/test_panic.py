"""A defect of the core (a Rust panic) reaches Python as InternalError with its message, a
FlakelabError like any other, and the interpreter goes on: never an abort of Blender."""

import subprocess
import sys

import pytest

import flakelab
from flakelab import _native


def test_a_panic_is_an_internal_error_with_its_reason():
    with pytest.raises(flakelab.InternalError, match="internal error in Flakelab.*boom at stage 3"):
        _native._panic_for_tests("boom at stage 3")
    assert issubclass(flakelab.InternalError, flakelab.FlakelabError)
    # The module still works after it.
    assert flakelab.preset("silver-metallic")["name"]


def test_a_panic_does_not_end_the_process():
    code = (
        "import flakelab\n"
        "try:\n    flakelab._native._panic_for_tests('deliberate')\n"
        "except flakelab.FlakelabError as e:\n    print('caught:', e)\n"
        "print('still running')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "caught: internal error in Flakelab (please report it): deliberate" in r.stdout
    assert "still running" in r.stdout
