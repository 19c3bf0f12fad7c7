"""Shared test harness: the running stack, the SITL client, the UDP fault proxy, the
MAVLink fuzz rig."""
