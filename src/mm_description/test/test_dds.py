"""The graph's Fast DDS profile: a valid profile whose default writer heartbeat bounds a lost sample's repair,
set for the graph's processes unless the user names a profile of their own."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mm_description.runtime.dds import FASTDDS_PROFILES, PROFILES_VARIABLE, dds_environment

NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_gives_every_writer_a_heartbeat_well_below_fast_dds_default_of_3_s() -> None:
    root = ET.parse(FASTDDS_PROFILES).getroot()
    writers = root.findall("dds:profiles/dds:data_writer", NS)
    (default,) = [w for w in writers if w.get("is_default_profile") == "true"]
    period = default.find("dds:times/dds:heartbeatPeriod", NS)
    assert period is not None
    seconds = int(period.findtext("dds:sec", namespaces=NS)) + int(period.findtext("dds:nanosec", namespaces=NS)) * 1e-9
    assert 0.0 < seconds <= 0.1
    # Nothing else: ROS QoS (reliability, history, depth, durability) stays the contract's.
    assert [child.tag.split("}")[1] for child in default] == ["times"]


def test_the_environment_gets_the_profile_unless_it_names_one() -> None:
    assert dds_environment({}) == {PROFILES_VARIABLE: str(FASTDDS_PROFILES)}
    assert dds_environment({PROFILES_VARIABLE: ""})[PROFILES_VARIABLE] == str(FASTDDS_PROFILES)
    assert dds_environment({PROFILES_VARIABLE: "/mine.xml"}) == {PROFILES_VARIABLE: "/mine.xml"}
