"""Fixtures of the compare tests."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

from tests.compare.recorded import write_recording
from workbench import Message


@pytest.fixture
def recordings(tmp_path: Path):
    """``write(name, channels, metadata)`` → path of a new recording in a temporary folder."""

    def write(name: str, channels: Mapping[str, Iterable[Message]], metadata: Mapping[str, str] | None = None) -> Path:
        return write_recording(tmp_path / name, channels, metadata)

    return write
