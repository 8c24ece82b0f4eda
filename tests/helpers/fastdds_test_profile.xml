<?xml version="1.0" encoding="UTF-8" ?>
<!-- Test runs only.
     - A participant that dies is noticed after 3 s instead of Fast DDS's 20 s (the
       consumer-crash tests wait for the graph to lose it).
     - A service answers even when the client's reply reader is discovered late: rmw_fastrtps
       waits for that match only up to the response writer's max_blocking_time (100 ms by
       default), which a loaded machine exceeds ("failed to send response (timeout)"). -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="hipcal_tests" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="hipcal_tests_writer" is_default_profile="true">
      <qos>
        <reliability>
          <max_blocking_time><sec>10</sec><nanosec>0</nanosec></max_blocking_time>
        </reliability>
      </qos>
    </data_writer>
  </profiles>
</dds>
