"""Fixtures of the interop suite: the built Agent and PX4-like client, run as processes.

Nothing here builds anything: the artefacts come from ``interop/build.sh`` (into
``interop/.cache``); without them every test is skipped with the reason.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from interop_support import AGENT, CLIENT, Process, free_udp_port, start_agent, start_client


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "interop: needs the artefacts of interop/build.sh")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    missing = [str(p) for p in (AGENT, CLIENT) if not os.access(p, os.X_OK)]
    for item in items:
        item.add_marker(pytest.mark.interop)
        if missing:
            item.add_marker(pytest.mark.skip(
                reason="interop artefacts not built (run interop/build.sh): missing "
                       + ", ".join(missing)))


@pytest.fixture(scope="module")
def vehicle_synct() -> Iterator[tuple[Process, Process]]:
    """Agent + PX4-like client with time sync on (PX4's default, UXRCE_DDS_SYNCT=1)."""
    port = free_udp_port()
    agent = start_agent(port)
    try:
        client = start_client(port, synct=True)
    except BaseException:
        agent.stop()
        raise
    yield agent, client
    client.stop()
    agent.stop()
