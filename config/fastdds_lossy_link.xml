<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for a lossy link (benchmarks/hosts.py, docs/hosts.md): export
  FASTRTPS_DEFAULT_PROFILES_FILE=<this file> for every node of the cell.

  A reliable writer resends a lost sample when a reader answers its heartbeat with a NACK.
  Fast DDS sends that heartbeat every 3 s by default, so on a link that drops packets a lost
  sample of a sparse topic (a service request or reply, an optimal posture) arrives seconds
  late. Here writers send one every 100 ms and readers answer within 5 ms: a loss costs about
  a tenth of a second, for a few small messages per writer and period. QoS set by the nodes
  (reliability, durability, history, depth) still wins over these profiles.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="lossy_link_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="lossy_link_reader" is_default_profile="true">
      <times>
        <heartbeatResponseDelay>
          <sec>0</sec>
          <nanosec>5000000</nanosec>
        </heartbeatResponseDelay>
      </times>
    </data_reader>
  </profiles>
</dds>
