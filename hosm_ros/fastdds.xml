<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS defaults of every hosm_ros process (FASTDDS_DEFAULT_PROFILES_FILE, unless the user
     sets one). A reliable writer repairs a lost sample only when its next heartbeat draws a
     NACK; Fast DDS's default heartbeat is every 3 s, so a UDP datagram dropped by a full socket
     buffer held back every later sample of that topic for up to 3 s, and was lost for good if
     the writer exited first (a recorder then missed the end of a run). 50 ms makes repairs
     prompt and lets a writer's wait for acknowledgements at exit end in milliseconds. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="hosm_ros_default_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
