"""The autopilot process: links, the control loop on vehicle time, modes and telemetry.

:mod:`.node` wires the pure parts (:mod:`.navigation`, :mod:`.guidance`,
:mod:`.control`, :mod:`asr_autopilot.safety.supervisor`) to the two links; :mod:`.vehicle_io`
and :mod:`.telemetry` convert between SI values and MAVLink fields; :mod:`.gcs`
answers the ground station; :mod:`.settings` loads ``config/autopilot.toml``.
"""
