"""Fixtures for the io tests: a small complete sequence written into tmp_path."""

from __future__ import annotations

from pathlib import Path

import pytest
from io_sequence_factory import Truth, write_sequence


@pytest.fixture
def sequence(tmp_path: Path) -> Truth:
    return write_sequence(tmp_path / "seq")
