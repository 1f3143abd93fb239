"""The ebus-abs contract: CAN matrix (DBC), E2E-protected frame codecs, topic table, QoS, units."""
