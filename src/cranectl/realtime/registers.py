"""The register map of the Modbus TCP rig, shared by its server
(:mod:`cranectl.realtime.server`, whose docstring documents the map) and its client
(:mod:`cranectl.realtime.client`): the addresses, each field's size and kind, the status
bits, and the conversions of values to and from 16-bit registers (big-endian, the high
word first).

>>> regs_to_f32(f32_to_regs([0.5, -2.0])).tolist()
[0.5, -2.0]
>>> regs_to_str(str_to_regs("chapter", 8))
'chapter'
"""

from __future__ import annotations

import numpy as np

PROTOCOL, PRESET, TS, FULL_SCALE, FAULTS = 0, 1, 9, 11, 17
CONFIG_END = 18
T, Q, STATUS, SEQ, T_FAULT, T_SAFE = 100, 104, 114, 115, 116, 120
MEAS_END = 124
PWM, MODE = 200, 206
CMD_END = 207
DROPOUT, NAN_MASK, NAN_COUNT, SPIKE_MASK, SPIKE_COUNT, SPIKE_SIZE = 300, 301, 302, 303, 304, 305
STUCK_MASK, MASS, PUSH, DRIVE, RESET, HOME = 307, 308, 310, 316, 319, 320
INJECT_END = 326

#: fields: address -> (registers, kind); kind: u16, f32, f64, str
FIELDS = {
    PROTOCOL: (1, "u16"), PRESET: (8, "str"), TS: (2, "f32"), FULL_SCALE: (6, "f32"),
    FAULTS: (1, "u16"), T: (4, "f64"), Q: (10, "f32"), STATUS: (1, "u16"), SEQ: (1, "u16"),
    T_FAULT: (4, "f64"), T_SAFE: (4, "f64"), PWM: (6, "f32"), MODE: (1, "u16"),
}
INJECT_FIELDS = {
    DROPOUT: (1, "u16"), NAN_MASK: (1, "u16"), NAN_COUNT: (1, "u16"), SPIKE_MASK: (1, "u16"),
    SPIKE_COUNT: (1, "u16"), SPIKE_SIZE: (2, "f32"), STUCK_MASK: (1, "u16"), MASS: (2, "f32"),
    PUSH: (6, "f32"), DRIVE: (3, "u16"), RESET: (1, "u16"), HOME: (6, "f32"),
}
WRITABLE = {PWM, MODE} | set(INJECT_FIELDS)
STATUS_SAFE, STATUS_WATCHDOG, STATUS_INJECTED, STATUS_DROPOUT = 1, 2, 4, 8


def f32_to_regs(vals) -> list[int]:
    return np.asarray(vals, dtype=">f4").view(">u2").astype(int).tolist()


def f64_to_regs(vals) -> list[int]:
    return np.asarray(vals, dtype=">f8").view(">u2").astype(int).tolist()


def regs_to_f32(regs) -> np.ndarray:
    return np.asarray(regs, dtype=">u2").view(">f4").astype(float)


def regs_to_f64(regs) -> np.ndarray:
    return np.asarray(regs, dtype=">u2").view(">f8").astype(float)


def str_to_regs(s: str, n: int) -> list[int]:
    b = s.encode("ascii")[: 2 * n].ljust(2 * n, b"\0")
    return np.frombuffer(b, dtype=">u2").astype(int).tolist()


def regs_to_str(regs) -> str:
    return np.asarray(regs, dtype=">u2").tobytes().rstrip(b"\0").decode("ascii", "replace")
