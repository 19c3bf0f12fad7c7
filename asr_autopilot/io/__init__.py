"""The edges: the one pymavlink adapter, links (UDP, TCP, serial), MAVLink 2 signing,
wire conversions (vehicle messages, telemetry), atomic state files, the truth-file
format and the Rerun recording. The only package that imports pymavlink or rerun."""
