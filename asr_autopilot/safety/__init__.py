"""Safety: the supervisor's modes, arming checks and failsafes. Pure: health in, decision
out."""
