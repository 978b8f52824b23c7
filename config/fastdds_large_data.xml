<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for full-rate raw cameras between processes on one machine (recorder,
     camera drivers, benchmark): select it with
       export FASTRTPS_DEFAULT_PROFILES_FILE=<repo>/config/fastdds_large_data.xml
     in every process that publishes or records the images. The default shared-memory segment
     (512 KB) cannot carry a 3 MB frame, so Fast DDS falls back to fragmented UDP on loopback and
     a best-effort subscriber loses about half the frames; a 256 MB segment carries them whole.
     UDP (discovery, and peers without shared memory) is restricted to the loopback interface. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>star_shm_large</transport_id>
      <type>SHM</type>
      <segment_size>268435456</segment_size>
      <port_queue_capacity>1024</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>star_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="star_large_data" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>star_shm_large</transport_id>
        <transport_id>star_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
