"""Real time: one fixed-rate loop for the simulated crane and for rigs, the Rig
interface and its wrappers, a simulated rig over Modbus TCP, and the safety supervisor.

The Modbus parts need the ``rig`` extra (``pip install "cranectl[rig]"``, pymodbus);
they are imported only when used.
"""

from .loop import RealTimeLoop, RunResult, TimingStats, request_realtime
from .rig import (
    PROTOCOL_VERSION,
    HardwareRig,
    Measurement,
    Rig,
    RigError,
    RigInfo,
    RigMismatch,
    SimCrane,
    SimRig,
    measurement_to_q,
    q_to_rig,
)
from .state import load_controller_state, save_controller_state
from .supervisor import Event, SafetyLimits, Supervisor
from .wrappers import ForcePWM, Noise, Quantise, RateLimit, RigWrapper, Saturate, TransportDelay

__all__ = [
    "PROTOCOL_VERSION", "Event", "ForcePWM", "HardwareRig", "Measurement", "Noise", "Quantise",
    "RateLimit", "RealTimeLoop", "Rig", "RigError", "RigInfo", "RigMismatch", "RigWrapper",
    "RunResult", "SafetyLimits", "Saturate", "SimCrane", "SimRig", "Supervisor", "TimingStats",
    "TransportDelay", "load_controller_state", "measurement_to_q", "q_to_rig", "request_realtime",
    "save_controller_state",
]
