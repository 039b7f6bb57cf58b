"""Shared fixtures: the repository root and the `evasion` binary built by `cargo test`."""

import os
import pathlib
import warnings

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def evasion_bin() -> str:
    """The CLI binary (`$EVASION_BIN`, set by tests/python_binding.rs)."""
    path = os.environ.get("EVASION_BIN")
    if not path or not os.path.exists(path):
        pytest.fail("EVASION_BIN must name the evasion binary (tests/python_binding.rs sets it)")
    return path


@pytest.fixture
def no_warnings():
    """Turns every warning inside the test into an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield
