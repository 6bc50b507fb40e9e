<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.9 participant profile for the skyflock interop tests: loopback only.

  * the builtin transports (UDPv4 on every interface, shared memory) are disabled;
  * the one transport is UDPv4 whitelisted to 127.0.0.1;
  * discovery (metatraffic) and user data listen on unicast 127.0.0.1 only, with
    well-known ports (port 0 = computed from domain id and participant id);
  * no multicast locators at all, and the only initial peer is 127.0.0.1
    (so no SPDP announcement ever goes to a multicast group).

  fastdds_peer refuses to run unless this profile loads and checks out.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>skyflock_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- initial peer 127.0.0.1 without a port: announce to the well-known
             discovery ports of participant ids 0..119 (Cyclone's agents use
             ParticipantIndex auto with MaxAutoParticipantIndex 120). -->
        <maxInitialPeersRange>120</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="skyflock_loopback">
      <rtps>
        <name>skyflock_fastdds_peer</name>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>skyflock_udp_loopback</transport_id>
        </userTransports>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
