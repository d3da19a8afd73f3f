<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the graph's processes (FASTRTPS_DEFAULT_PROFILES_FILE; docs/reliability.md).
  A reliable writer repairs a lost sample, and learns that its samples arrived, on its periodic
  heartbeat. Fast DDS's default period is 3 s: a sample dropped on the way (a full shared-memory
  queue on a loaded machine) holds back every later sample of that writer at the reader for up to
  3 s, and a writer that exits before then loses them. 100 ms bounds both; ROS QoS (reliability,
  history, depth, durability) still comes from the contract (mm_description.topics).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="mm_graph_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
