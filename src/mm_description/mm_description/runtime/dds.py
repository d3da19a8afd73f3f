"""The middleware settings of the graph's processes (no ROS imports): the Fast DDS profile that bounds a reliable
writer's repair of a lost sample (``config/fastdds_profiles.xml``, a 100 ms heartbeat instead of Fast DDS's 3 s;
why: docs/reliability.md, "Delivery at the end of a run").

A user's own profile wins: :func:`dds_environment` sets the variable only where it is unset. Other RMWs ignore it.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from importlib import resources
from pathlib import Path

#: The graph's Fast DDS XML profile (installed with the package; also under share/mm_description/config).
FASTDDS_PROFILES = Path(str(resources.files("mm_description") / "config" / "fastdds_profiles.xml"))
#: The variable Fast DDS 2.x reads its default XML profile file from.
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"


def dds_environment(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """`env` with :data:`PROFILES_VARIABLE` set to :data:`FASTDDS_PROFILES` unless it names a file already."""
    if not env.get(PROFILES_VARIABLE):
        env[PROFILES_VARIABLE] = str(FASTDDS_PROFILES)
    return env
