"""cranectl: adaptive anti-swing control of 3D overhead cranes.

A verified 5-DOF model of the InTeCo-type 3D crane, a fuzzy CMAC compensator with
Lyapunov-stable online learning, PD/PID/anti-swing controllers, a sampled-data
simulator and the chapter's experiment as the main job (``cranectl chapter``).
"""

from ._layout import COORD_NAMES, INPUT_NAMES, STATE_NAMES, STATE_UNITS

__version__ = "0.1.0"

__all__ = ["COORD_NAMES", "INPUT_NAMES", "STATE_NAMES", "STATE_UNITS", "__version__"]
