"""Running the system off the robot: the offline closed loop of asr-sim, metrics,
figures, and the process group that runs asr-sitl and asr-autopilot together."""
