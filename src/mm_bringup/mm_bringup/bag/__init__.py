"""rosbag2 bags of MCAP files without ROS: write, read, summarize and recover them.

A bag is a directory ``DIR/`` of ``DIR/<name>_0.mcap`` (``_1``, ... once it splits) and ``DIR/metadata.yaml``
(rosbag2 metadata version 8) that ``ros2 bag``, Foxglove and ``rosbags`` open (docs/design.md, "Recording").
Modules: :mod:`.writer` (``mcap.writer``), :mod:`.reader` (``mcap.reader``), :mod:`.recovery`, :mod:`.metadata`
(definitions, QoS with ``rosbags.interfaces`` enums, ``metadata.yaml``). This is the public API; nothing outside
the package imports its modules. The analysis's column reader is :mod:`mm_bringup.analysis.columns`.
"""

from mm_bringup.bag.errors import BagDamagedError, BagError, BagExistsError, BagUsageError, MessageDefinitionError
from mm_bringup.bag.metadata import (
    INFINITE_DURATION_NS,
    BagInfo,
    DurabilityPolicy,
    History,
    Liveliness,
    QosProfile,
    Reliability,
    TopicInfo,
    bag_info,
    dump_offered_qos,
    message_definition,
    parse_offered_qos,
    type_description_hash,
)
from mm_bringup.bag.reader import BagMessage, file_messages, finalized, read_messages
from mm_bringup.bag.recovery import RecoveryReport, recover
from mm_bringup.bag.writer import BagWriter

__all__ = [
    "BagDamagedError", "BagError", "BagExistsError", "BagInfo", "BagMessage", "BagUsageError", "BagWriter",
    "DurabilityPolicy", "History", "INFINITE_DURATION_NS", "Liveliness", "MessageDefinitionError", "QosProfile",
    "RecoveryReport", "Reliability", "TopicInfo", "bag_info", "dump_offered_qos", "file_messages", "finalized",
    "message_definition", "parse_offered_qos", "read_messages", "recover", "type_description_hash",
]
