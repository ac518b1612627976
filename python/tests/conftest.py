"""Shared paths: the repository's examples, whatever the directory pytest runs in."""

import pathlib

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture
def examples() -> pathlib.Path:
    return EXAMPLES
