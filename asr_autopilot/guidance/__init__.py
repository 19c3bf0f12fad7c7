"""Guidance: trajectories and the paper's scenarios, the reference window of each mode,
and the mission runner that turns typed mission commands into references. Pure: vehicle
time in, arrays out."""
