"""asr-autopilot: MPC trajectory tracking for an amphibious spherical robot (ASR).

The control law is the incremental, constrained MPC of Liu et al., "Trajectory
Tracking Control of an Amphibious Spherical Robot Using MPC Approach" (the paper);
equation numbers in docstrings refer to it.
"""

from asr_autopilot.version import __version__

__all__ = ["__version__"]
