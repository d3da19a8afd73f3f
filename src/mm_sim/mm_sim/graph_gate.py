"""The bridge's start gate: whether every reader and writer of the graph has matched every peer it will need.

The contract's per-tick topics are volatile: a sample written before both ends of a pair have matched is lost for
that reader, and the first tick is written once. Discovery is asymmetric (a reader can match a writer that has
not matched it yet), and the graph's counts (``count_publishers``) come from the ROS graph cache, which is fed by
its own discovery topic and can lag the endpoints' matching in either direction. So the gate asks, for every
endpoint it knows of (the bridge's own, and those the nodes report on /diagnostics as
``matched_publishers:<topic>`` / ``matched_subscriptions:<topic>``), that its matched count reach the larger of the
graph cache's count of the other side and the number of reported endpoints of the other side.

No rclpy: the bridge passes its endpoints and the graph counts in.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping

#: (writer?, topic): an endpoint's side and topic.
Endpoint = tuple[bool, str]


def unmatched(reports: Mapping[str, Mapping[Endpoint, str | int]], awaited: Iterable[str],
              graph_count: Callable[[bool, str], int], *, ignored: Iterable[str] = ()) -> list[str]:
    """The endpoints not yet matched with every peer they need, one readable line each; empty: the graph is ready.

    `reports`: per node (the bridge's own endpoints under its own name), its endpoints' matched counts (a reader's
    matched writers, a writer's matched readers; a non-integer text counts as not matched). `awaited`: nodes whose
    report must be present. `graph_count(writer, topic)`: the ROS graph's count of `topic`'s writers (`writer`) or
    readers. Topics in `ignored` (not per tick: /diagnostics, the URDF) are not waited for.
    """
    skip = set(ignored)
    reported = Counter(ep for endpoints in reports.values() for ep in endpoints if ep[1] not in skip)
    missing = [f"{node}: no report yet" for node in sorted(set(awaited) - set(reports))]
    for node in sorted(reports):
        for (writer, topic), matched in sorted(reports[node].items()):
            if topic in skip:
                continue
            needed = max(graph_count(not writer, topic), reported[(not writer, topic)])
            text = str(matched)
            if not text.isdigit() or int(text) < needed:
                side = "writer" if writer else "reader"
                peers = "readers" if writer else "writers"
                missing.append(f"{node}: {side} of {topic} matched {text} of {needed} {peers}")
    return missing
