<?xml version="1.0" encoding="UTF-8" ?>
<!-- Test runs only: a participant that dies is noticed after 3 s instead of Fast DDS's 20 s
     (the consumer-crash tests wait for the graph to lose it). -->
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
  </profiles>
</dds>
