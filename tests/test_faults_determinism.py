"""Fault matrix 5: two lockstep runs with the same seed record byte-identical payloads.

The hardware is the paper preset with 20 % loss on both radio directions, so that the seeded random
generator of the link is exercised. Compared: per topic, the sequence of raw CDR payloads in the
bag. Left out, with the reason:

- ``/diagnostics``: how many messages there are, and some of their values, depend on the wall
  clock — the recorder reports every 0.25 s of wall time (its per-topic counts at that instant),
  the control nodes send an idle report after 1 s of wall time without a tick, and the bridge's
  ``lockstep_timeouts`` counter counts wall-clock waits.
- the MCAP log times: the recorder stamps each message with the newest /clock it has seen, and
  which of /clock and a state message of the same tick arrives first is up to the scheduler.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import yaml
from mcap.reader import make_reader

from mm_bringup.orchestration.run import execute
from mm_bringup.orchestration.run_config import RunOptions, prepare
from mm_description import topics as T
from mm_sim.bridge_config import BridgeConfig

DURATION_S = 2.0
EXCLUDED = {T.DIAGNOSTICS.name}


def payloads(bag: Path) -> dict[str, list[bytes]]:
    """Raw CDR payloads of every message in the bag's MCAP file, per topic, in file order."""
    out: dict[str, list[bytes]] = defaultdict(list)
    (mcap,) = bag.glob("*.mcap")
    with mcap.open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out[channel.topic].append(bytes(message.data))
    return out


def test_two_lockstep_runs_with_the_same_seed_record_identical_payloads(tmp_path: Path) -> None:
    preset = tmp_path / "lossy.yaml"
    preset.write_text(yaml.safe_dump({"extends": "paper", "link": {"command_loss": 0.2, "sensor_loss": 0.2}}))
    bags = []
    for name in ("a", "b"):
        result = execute(prepare(RunOptions(hardware=str(preset), duration_s=DURATION_S, seed=7, out=tmp_path / name,
                                            progress=False,
                                            analyse=False)))
        assert result.failures == [], result.failures
        bags.append(payloads(result.out / "bag"))
    a, b = bags
    assert set(a) == set(b)
    compared = sorted(set(a) - EXCLUDED)
    assert {T.CLOCK.name, T.GROUND_TRUTH_JOINT_STATES.name, T.ARM_EFFORT.name,
            T.ROBOT_DESCRIPTION.name} <= set(compared)
    for topic in compared:
        assert len(a[topic]) == len(b[topic]), topic
        first = next((i for i, (x, y) in enumerate(zip(a[topic], b[topic])) if x != y), None)
        assert first is None, f"{topic}: message {first} differs"
    ticks = round(DURATION_S * BridgeConfig.control_rate_hz)
    assert len(a[T.GROUND_TRUTH_ODOM.name]) == ticks
