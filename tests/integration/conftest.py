from __future__ import annotations

import pytest

import cosim


@pytest.fixture(scope="session")
def guidance_ds():
    """The guidance scene, run once for the session (stopped shortly after contact)."""
    return cosim.run("guidance", stop_time=0.2)
