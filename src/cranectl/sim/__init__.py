"""The sampled-data closed loop and its result."""

from .loop import Quantizer, check_steps, hanging_state, simulate
from .result import SimResult, atomic_write

__all__ = ["Quantizer", "SimResult", "atomic_write", "check_steps", "hanging_state", "simulate"]
