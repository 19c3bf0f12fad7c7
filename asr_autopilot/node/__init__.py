"""The autopilot process: links, the control loop on vehicle time, modes and telemetry.

:mod:`.node` wires the pure parts (estimation, guidance, control,
:mod:`asr_autopilot.safety.supervisor`) to the two links and runs the loop;
:mod:`.clock` says which control instant is due on the vehicle's time;
:mod:`.vehicle_side` and :mod:`.gcs_side` serve the two links (:mod:`.gcs` answers
commands and parameters, :mod:`.missions` the mission protocol); :mod:`.references`
picks each mode's reference; :mod:`.reports` builds the telemetry.
"""
