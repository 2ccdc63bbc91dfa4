"""The sampled-data closed loop and its result."""

from .loop import Quantizer, check_steps, hanging_state, simulate
from .._io import atomic_write
from .result import SimResult

__all__ = ["Quantizer", "SimResult", "atomic_write", "check_steps", "hanging_state", "simulate"]
