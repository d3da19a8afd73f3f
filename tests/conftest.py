"""Fixtures shared by the topic-level tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from mm_bringup.processes import lease_domain


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID leased for this test alone (:func:`mm_bringup.processes.lease_domain`): no concurrent
    test session or `mm run` on this machine uses it while the test runs. (A run started with `execute()` and
    no domain leases one of its own.)"""
    with lease_domain() as lease:
        yield lease.domain_id
