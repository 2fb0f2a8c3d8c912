<?xml version="1.0" encoding="UTF-8" ?>
<!-- semsafe: both nodes on one machine over loopback (docs/evaluation.md, transport). Interface
     lo, no multicast, unicast discovery to 127.0.0.1 (participant indices 0..29 are probed, so up to
     30 participants per domain on this host). Pass it to a node (option dds-config) or set
     CYCLONEDDS_URI. -->
<CycloneDDS xmlns="https://cdds.io/config" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:schemaLocation="https://cdds.io/config https://raw.githubusercontent.com/eclipse-cyclonedds/cyclonedds/master/etc/cyclonedds.xsd">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo" />
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>29</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1" />
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
