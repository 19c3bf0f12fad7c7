"""Running the system off the robot: the offline closed loop of asr-sim, metrics,
figures, the process group, the stack launcher (stack.py) that runs asr-sitl and
asr-autopilot together, and a system benchmark's ``--baseline REV`` run (baseline.py)."""
