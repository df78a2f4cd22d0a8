"""The compile settings of the tests that build generated C (test_compiled.py,
test_sweep.py): ``-O0`` (the tests check values, not speed; it compiles ~3x faster) and one
cache folder per pytest session, shared by both files, unless the environment chooses
(``CLOSEDCHAIN_CFLAGS``, ``CLOSEDCHAIN_CACHE_DIR``). Import the fixture into a test module
to apply it there."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="module", autouse=True)
def compile_settings(tmp_path_factory):
    patch = pytest.MonkeyPatch()
    if not os.environ.get("CLOSEDCHAIN_CACHE_DIR"):
        patch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))
    if not os.environ.get("CLOSEDCHAIN_CFLAGS"):
        patch.setenv("CLOSEDCHAIN_CFLAGS", "-O0")
    yield
    patch.undo()
