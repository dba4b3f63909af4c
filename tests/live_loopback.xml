<?xml version="1.0" encoding="UTF-8"?>
<!-- DDS on this machine only: the loopback interface, no multicast (discovery included),
     unicast discovery to 127.0.0.1. The live tests and benchmark set CYCLONEDDS_URI to it. -->
<CycloneDDS>
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
