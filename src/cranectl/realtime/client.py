"""The client side of the Modbus TCP rig (:mod:`cranectl.realtime.server` is the rig,
:mod:`cranectl.realtime.registers` the register map both speak): a
:class:`~cranectl.realtime.rig.Rig` for the real-time loop.

Per control period it sends two requests: a read of the measurement block (time stamp,
five coordinates, status) at the start of the period, and a write of the PWM command
and mode after the controller ran. On connecting it reads the rig's configuration and
refuses (:class:`~cranectl.realtime.rig.RigMismatch`) a rig whose protocol version,
preset or sample time differ from what the client expects. A request that times out is
a missing sample (the supervisor counts them); a closed or refused connection raises
:class:`~cranectl.realtime.rig.RigError` (a dead connection).
"""

from __future__ import annotations

import math
import time
from urllib.parse import urlparse

import numpy as np

from . import registers as M
from .rig import PROTOCOL_VERSION, Measurement, Rig, RigError, RigInfo, RigMismatch


#: Seconds after a reconnection in which a write refused as busy is taken for the rig
#: still holding control for our previous connection (a missed command, not a fault).
RECONNECT_GRACE = 1.0


def _pymodbus():
    try:
        import pymodbus.client as pc
        import pymodbus.exceptions as pe
    except ImportError:
        raise RuntimeError('the Modbus rig needs pymodbus: pip install "cranectl[rig]"') from None
    return pc, pe


def parse_url(url: str) -> tuple[str, int]:
    """``tcp://HOST:PORT`` -> (host, port); a one-line ValueError otherwise."""
    u = urlparse(url)
    if u.scheme not in ("tcp", "modbus") or not u.hostname or u.port is None:
        raise ValueError(f"rig address must look like tcp://127.0.0.1:5020, got {url!r}")
    return u.hostname, u.port


class ModbusRig(Rig):
    """The simulated (or any register-compatible) rig at ``host:port``.

    ``preset`` and ``ts``: what the client expects (None: accept what the rig reports).
    ``timeout`` [s] per request (default: half the rig's sample time, at least 5 ms).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 5020, *, preset: str | None = None,
                 ts: float | None = None, timeout: float | None = None):
        pc, pe = _pymodbus()
        import logging

        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        self._pe = pe
        self.host, self.port = host, int(port)
        self.client = pc.ModbusTcpClient(host, port=self.port, timeout=timeout or 1.0, retries=0,
                                         reconnect_delay=0.0)
        self.info = RigInfo(f"modbus://{host}:{self.port}", "", float("nan"), (0.0, 0.0, 0.0))
        try:
            ok = self.client.connect()
        except Exception as e:  # a host name that does not resolve, a refused connection
            ok, why = False, f" ({type(e).__name__}: {e})"
        else:
            why = ""
        if not ok:
            raise RigError(f"cannot connect to the rig at {host}:{port}{why}")
        try:
            rr = self._call(self.client.read_holding_registers, 0, count=M.CONFIG_END,
                            device_id=1)
            if rr is None:
                raise RigError(f"{self.info.name} did not answer the configuration request "
                               f"(is it a cranectl rig?)")
            cfg = self._regs(rr, "configuration", M.CONFIG_END)
        except RigError:
            self.client.close()
            raise
        proto = cfg[M.PROTOCOL]
        name = f"modbus://{host}:{self.port}"
        if proto != PROTOCOL_VERSION:
            self.client.close()
            raise RigMismatch(f"rig {name} speaks protocol version {proto}, this client speaks "
                              f"{PROTOCOL_VERSION}")
        rig_ts = float(M.regs_to_f32(cfg[M.TS:M.TS + 2])[0])
        self.info = RigInfo(name, M.regs_to_str(cfg[M.PRESET:M.PRESET + 8]),
                            # float32 on the wire: round to the nearest microsecond
                            round(rig_ts, 6),
                            tuple(float(v) for v in M.regs_to_f32(cfg[M.FULL_SCALE:M.FULL_SCALE + 6])))
        self.faults_enabled = bool(cfg[M.FAULTS])
        try:
            self.info.check(preset=preset, ts=ts)
        except RigMismatch:
            self.client.close()
            raise
        self._set_timeout(timeout or max(0.005, 0.8 * self.info.ts))
        self._m = Measurement()
        self._last_seq = None
        self.status = 0
        self.timeouts = 0
        self._t_reconnect = -math.inf
        self._cmd = [0] * (M.CMD_END - M.PWM)

    def _set_timeout(self, timeout):
        # the sync client keeps its timeout in its comm parameters
        self.client.comm_params.timeout_connect = timeout
        self.timeout = timeout

    def _timed_out(self):
        """A request went unanswered in time: count it, and reconnect so that a late
        answer cannot be taken for the next request's (the next request reconnects;
        if the rig is gone, that raises ConnectionException, a dead connection)."""
        self.timeouts += 1
        self.client.close()
        self._t_reconnect = time.perf_counter()

    def _call(self, request, *args, **kwargs):
        """One request: its response, or None when it went unanswered in time (a
        timeout, or an answer that was not the one asked for, e.g. another transaction
        id). Anything else that goes wrong on the connection (reset or closed by the
        peer, an answer that is not Modbus) raises :class:`RigError`: a dead
        connection."""
        for attempt in (0, 1):
            try:
                return request(*args, **kwargs)
            except self._pe.ModbusIOException:
                return None
            except (self._pe.ConnectionException, OSError) as e:
                # closed by the rig (e.g. idle while the controller compiled): one new
                # connection and the request again; a rig that is gone refuses it
                if attempt == 0 and self._reconnect():
                    continue
                what = str(e) if isinstance(e, self._pe.ConnectionException) \
                    else f"{type(e).__name__}: {e}"
                raise RigError(f"connection to {self.info.name} lost ({what})") from None
            except Exception as e:  # a garbled answer
                raise RigError(f"connection to {self.info.name} lost "
                               f"({type(e).__name__}: {e})") from None

    def _reconnect(self) -> bool:
        self._t_reconnect = time.perf_counter()
        try:
            self.client.close()
            return bool(self.client.connect())
        except Exception:
            return False

    def _busy(self, rr):
        if getattr(rr, "exception_code", None) == 6:  # SERVER_DEVICE_BUSY
            raise RigError(f"rig {self.info.name} is controlled by another client (its "
                           f"writes are refused until that one disconnects)")

    def _regs(self, rr, what, count):
        if rr.isError():
            raise RigError(f"rig {self.info.name} refused the {what} request: {rr}")
        regs = getattr(rr, "registers", None)
        if not isinstance(regs, list) or len(regs) != count:
            n = len(regs) if isinstance(regs, list) else None
            raise RigError(f"rig {self.info.name} answered the {what} request with {n} "
                           f"registers, not {count} (is it a cranectl rig?)")
        return regs

    def read(self) -> Measurement:
        m = self._m
        rr = self._call(self.client.read_holding_registers, M.T, count=M.T_FAULT - M.T,
                        device_id=1)
        if rr is None:
            self._timed_out()
            m.valid = False
            return m
        r = self._regs(rr, "measurement", M.T_FAULT - M.T)
        m.t = float(M.regs_to_f64(r[0:4])[0])
        m.q_rig[:] = M.regs_to_f32(r[4:14])
        self.status = r[14]
        m.valid = not (self.status & M.STATUS_DROPOUT)
        return m

    def write(self, cmd, safe: bool = False) -> None:
        c = self._cmd
        c[0:6] = M.f32_to_regs(cmd)
        c[6] = 1 if safe else 0
        rr = self._call(self.client.write_registers, M.PWM, c, device_id=1)
        if rr is None:
            self._timed_out()
            return
        if rr.isError():
            if (getattr(rr, "exception_code", None) == 6
                    and time.perf_counter() - self._t_reconnect < RECONNECT_GRACE):
                # just reconnected: the rig may not have seen our old connection close
                # yet and still hold control for it; this command is missed, not fatal
                self.timeouts += 1
                return
            self._busy(rr)
            raise RigError(f"rig {self.info.name} refused the command {list(cmd)}: {rr}")

    def close(self) -> None:
        try:
            if self.client.connected:
                self.client.write_registers(M.PWM, [0] * 6 + [1], device_id=1)
        except Exception:
            pass
        self.client.close()

    # ---- simulation control (servers started with --faults) ------------------------
    def inject(self, **faults) -> None:
        """Write fault-injection fields by name: dropout_ms, nan_mask, nan_count,
        spike_mask, spike_count, spike_size, stuck_mask, mass, push, drive, reset, home.
        Raises RigError if the rig has no fault-injection block or refuses a value."""
        if not self.faults_enabled:
            raise RigError(f"rig {self.info.name} was not started with fault injection (--faults)")
        addr = {"dropout_ms": M.DROPOUT, "nan_mask": M.NAN_MASK, "nan_count": M.NAN_COUNT,
                "spike_mask": M.SPIKE_MASK, "spike_count": M.SPIKE_COUNT,
                "spike_size": M.SPIKE_SIZE, "stuck_mask": M.STUCK_MASK, "mass": M.MASS,
                "push": M.PUSH, "drive": M.DRIVE, "reset": M.RESET, "home": M.HOME}
        # order matters: a count arms its mask, home precedes reset
        order = ["home", "nan_mask", "spike_mask", "spike_size", "nan_count", "spike_count",
                 "stuck_mask", "dropout_ms", "mass", "push", "drive", "reset"]
        for name in sorted(faults, key=lambda n: order.index(n) if n in order else -1):
            if name not in addr:
                raise ValueError(f"unknown fault {name!r}; choose from {', '.join(addr)}")
            a = addr[name]
            n, kind = M.INJECT_FIELDS[a]
            v = faults[name]
            if kind == "f32":
                regs = M.f32_to_regs(np.broadcast_to(np.asarray(v, float), n // 2))
            else:
                regs = [int(x) for x in np.broadcast_to(np.asarray(v), n)]
            old_timeout = self.timeout
            self._set_timeout(1.0)
            try:
                rr = self._call(self.client.write_registers, a, regs, device_id=1)
            finally:
                self._set_timeout(old_timeout)
            if rr is None:
                raise RigError(f"rig {self.info.name} did not answer fault {name}={v!r}")
            if rr.isError():
                self._busy(rr)
                raise RigError(f"rig refused fault {name}={v!r}: {rr}")

    def fault_times(self) -> tuple[float, float]:
        """(rig time the injected fault was first served, rig time safe mode was first
        commanded after it) [s]; NaN where it has not happened."""
        old_timeout = self.timeout
        self._set_timeout(1.0)
        try:
            rr = self._call(self.client.read_holding_registers, M.T_FAULT, count=8,
                            device_id=1)
            if rr is None:
                raise RigError(f"rig {self.info.name} did not answer the fault-times request")
            r = self._regs(rr, "fault times", 8)
        finally:
            self._set_timeout(old_timeout)
        return float(M.regs_to_f64(r[0:4])[0]), float(M.regs_to_f64(r[4:8])[0])


def connect(url: str, *, preset: str | None = None, ts: float | None = None) -> ModbusRig:
    host, port = parse_url(url)
    if not math.isfinite(port) or not 0 < port < 65536:
        raise ValueError(f"port must be in 1..65535, got {port}")
    return ModbusRig(host, port, preset=preset, ts=ts)
