"""Fixtures of the tools tests."""

from __future__ import annotations

import pytest

from acceldrive.tools.decode import FastDecoder


@pytest.fixture(scope="session")
def decoder() -> FastDecoder:
    return FastDecoder.from_files()

