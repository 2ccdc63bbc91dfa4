"""The sampled-data closed loop and its result."""

from .._io import atomic_write
from .checks import check_steps, plan_run
from .loop import Quantizer, hanging_state, simulate
from .result import ResultFileError, SimResult

__all__ = ["Quantizer", "ResultFileError", "SimResult", "atomic_write", "check_steps",
           "hanging_state", "plan_run", "simulate"]
