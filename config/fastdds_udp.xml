<?xml version="1.0" encoding="UTF-8"?>
<!-- Copyright 2026 The eha_control authors -->
<!-- SPDX-License-Identifier: Apache-2.0 -->
<!--
Fast DDS profile for a loop split over two hosts (docs/topic-contract.md,
"Across two hosts"): every participant uses UDPv4 only, no shared-memory
transport, so every sample of the loop goes over the network and what is
measured on one machine is what runs on two.

  export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/eha_control/config/fastdds_udp.xml

on both hosts, before starting any node (the same ROS_DOMAIN_ID on both).
Discovery stays multicast (SPDP on 239.255.0.1). Where the network drops
multicast, either set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
ROS_STATIC_PEERS=<the other host's address> (Jazzy), or uncomment the
initialPeersList below and put the other host's address in it (a list here
replaces Fast DDS's default peers, localhost included: list 127.0.0.1 too if
other nodes on this host must still be found).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>eha_udpv4</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="eha_udp_only" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>eha_udpv4</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <!--
      <builtin>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>192.0.2.10</address>
            </udpv4>
          </locator>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
      -->
    </rtps>
  </participant>
</profiles>
