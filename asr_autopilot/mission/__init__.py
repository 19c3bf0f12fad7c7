"""Missions: items, their checks, the vehicle side of the MAVLink mission protocol, the
store on disk, guidance from a mission, and the files ground stations write."""
