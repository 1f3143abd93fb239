"""ROS isolation for one pytest process, and the spin-until-or-deadline helper.

Importing this module reserves the process's own ROS_DOMAIN_ID (ebus_sim.engines.domains: a
lock file per ID, so parallel processes, such as pytest-xdist workers, two CI jobs or an
`ebus run` beside the tests, never share one) and restricts discovery to localhost. conftest.py
imports it before any test creates a Context; tests take the ID from the ``domain_id`` fixture.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from ebus_sim.engines.domains import reserve_domain_id

DOMAIN_ID = reserve_domain_id()
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` passes; returns predicate()."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return predicate()
        executor.spin_once(timeout_sec=0.01)
    return True


def wait_matched(executor, spin, pubs, proc) -> None:
    """Spin until every publisher in ``pubs`` has a subscriber (the recorder process ``proc``),
    or the process died: then fail with its stderr."""
    ok = spin(
        executor,
        lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
        or proc.poll() is not None,
        30,
    )
    assert ok and proc.poll() is None, proc.stderr.read() if proc.poll() is not None else ""
