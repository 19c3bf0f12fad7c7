"""The ground-station side: a small GCS client, the mission-protocol client, and the
.plan / WPL files ground stations write."""
