"""A simulated rig in its own process, reached over Modbus TCP (``cranectl rig serve``).

Why Modbus TCP (and not OPC UA): it is what the PLCs that drive industrial cranes
speak natively, and what a lab rig's I/O is most easily bridged to; a cycle is two
small request/response frames (read the measurement, write the command), cheap enough
for 100 Hz on loopback in pure Python; the register map below is the whole interface,
easy to reimplement on a PLC. OPC UA's typed address space, subscriptions and security
profiles are worth their weight for plant-wide supervision, not for a 100 Hz servo loop.
The server is pymodbus's (``pip install "cranectl[rig]"``).

The process runs a :class:`~cranectl.realtime.rig.SimCrane` in real time: every request
first advances the plant to the wall clock with the last PWM command held, as the rig's
drives hold it. Measurements pass through the rig's encoders (quantisation, model.md:
1.534e-3 rad, 10 um). A watchdog brings the horizontal drives to zero and holds the
load (the hoist brake, modelled as the holding force M_c g) when no command arrives for
``watchdog`` seconds.

Register map (holding registers, device id any; function codes 3 and 4 read, 16 and 23
write; every value big-endian, the high word first; float32 is IEEE 754 in two
registers, float64 in four):

========  =====  ==============  ======  =============================================
address   count  name            access  meaning
========  =====  ==============  ======  =============================================
0         1      PROTOCOL        r       protocol version (uint16), 1
1         8      PRESET          r       preset name, ASCII, NUL-padded (16 chars)
9         2      TS              r       sample time the rig is configured for [s], f32
11        6      FULL_SCALE      r       drive force at PWM = 1, x, y, R [N], 3 x f32
17        1      FAULTS          r       1 if the fault-injection block below exists
100       4      T               r       rig time stamp [s], f64 (frozen during dropout)
104       10     Q               r       x_w, y_w, alpha_I, beta_I, R [m, rad], 5 x f32,
                                         the rig's angle convention (hanging: pi/2, 0)
114       1      STATUS          r       bit 0 safe mode commanded, bit 1 watchdog
                                         tripped, bit 2 a fault injection is active,
                                         bit 3 no new sample (dropout)
115       1      SEQ             r       measurement counter mod 65536
116       4      T_FAULT         r       rig time the first injected fault was served [s]
120       4      T_SAFE          r       rig time safe mode was first commanded after it
200       6      PWM             rw      pwm_x, pwm_y, pwm_R in [-1, 1], 3 x f32
                                         (pwm_R positive winds the line up); reads
                                         back what the drives apply (after a
                                         watchdog trip: 0, 0, the holding PWM)
206       1      MODE            rw      0 run, 1 safe state (the supervisor holds)
========  =====  ==============  ======  =============================================

Fault injection (only with ``--faults``; otherwise these addresses do not exist):

========  =====  ==============  =============================================
300       1      DROPOUT         freeze the measurement (stale, flagged) for N ms
301       1      NAN_MASK        channels (bit 0 x_w ... bit 4 R) that read NaN ...
302       1      NAN_COUNT       ... for this many measurement reads
303       1      SPIKE_MASK      channels that read a spike ...
304       1      SPIKE_COUNT     ... for this many reads ...
305       2      SPIKE_SIZE      ... of this size [m or rad], f32
307       1      STUCK_MASK      encoders of these channels hold their value while set
308       2      MASS            set the payload mass now [kg], f32 (0: unchanged)
310       6      PUSH            impulse on the payload now, world X, Y, Z [N s], 3 x f32
316       3      DRIVE           drive gain per axis x, y, R [%] (100 healthy, 0 dead)
319       1      RESET           1: clear every injection, crane at rest at HOME
320       6      HOME            x_w, y_w, R of the reset position [m], 3 x f32 (reads back)
========  =====  ==============  =============================================

Validation: a request for an address not in the map, or one that splits a multi-register
value, gets ILLEGAL_ADDRESS; a write to a read-only register too; a value out of range
(a non-finite or |PWM| > 1, a mode other than 0/1, an injection beyond its range) gets
ILLEGAL_VALUE and changes nothing; a function other than 3, 4, 16, 23 gets
ILLEGAL_FUNCTION. A frame with a protocol id other than 0 or a length beyond the
Modbus limit (260 bytes) closes that connection. The server keeps serving after all of
these. It binds 127.0.0.1 unless given another host explicitly.

Access: a client from another host than this one connects only if its address is
allowed (``allow``; ``cranectl rig serve`` refuses a non-loopback bind without
``--allow``). One client controls the rig: the first connection that writes holds
control until it closes (or is closed idle); the others may read, and their writes
(16, 23) get SERVER_DEVICE_BUSY (6), so two runs can never both drive the crane. At most
``max_connections`` connections are served at once (more are closed at once), and a
connection that sends no complete frame for ``idle_timeout`` seconds is closed (an idle
client, or a frame that claims more bytes than it sends). Only the functions above are
answered (any other gets ILLEGAL_FUNCTION), every frame of a segment checked.

The crane stays where the last client left it (a second run starts from there) unless
``reset_on_control``: then a client taking control after none held it for ``watchdog``
seconds finds the crane at rest at HOME (a client reconnecting within that time, as
the package's client does after a timeout, continues where it was).
"""

from __future__ import annotations

import asyncio
import math
import signal
import sys
import time

import numpy as np

from .._layout import NX
from ..plant import preset as _preset
from .registers import (
    CMD_END,
    DRIVE,
    DROPOUT,
    FIELDS,
    HOME,
    INJECT_END,
    INJECT_FIELDS,
    MASS,
    MEAS_END,
    MODE,
    NAN_COUNT,
    NAN_MASK,
    PUSH,
    PWM,
    Q,
    RESET,
    SEQ,
    SPIKE_COUNT,
    SPIKE_MASK,
    SPIKE_SIZE,
    STATUS,
    STATUS_DROPOUT,
    STATUS_INJECTED,
    STATUS_SAFE,
    STATUS_WATCHDOG,
    STUCK_MASK,
    T,
    T_FAULT,
    T_SAFE,
    WRITABLE,
    f32_to_regs,
    f64_to_regs,
    regs_to_f32,
    regs_to_f64,
    regs_to_str,
    str_to_regs,
)
from .rig import PROTOCOL_VERSION, SimCrane

# ---- the protocol's limits (the register map: :mod:`cranectl.realtime.registers`) ----
MAX_FRAME = 260  # bytes, the Modbus TCP ADU limit
#: The function codes the map documents: read holding / input registers, write
#: multiple registers, read/write multiple registers (the last two write).
FUNCTIONS = (3, 4, 16, 23)
WRITE_FUNCTIONS = (16, 23)
#: Connections served at once; a connection closed after this long without a frame [s].
MAX_CONNECTIONS = 8
IDLE_TIMEOUT = 60.0


def stop_server_process(p, timeout: float = 5.0) -> None:
    """End a ``cranectl rig serve`` process started with :class:`subprocess.Popen`,
    whatever state it is in (SIGTERM, then SIGKILL after ``timeout`` s), and close its
    pipes."""
    import subprocess

    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout)
    for f in (p.stdin, p.stdout, p.stderr):
        if f is not None:
            f.close()


class RigState:
    """The simulated rig behind the registers: the crane, its encoders, the watchdog and
    the injected faults. Pure Python, independent of the protocol (tested directly)."""

    def __init__(self, params="chapter", ts: float = 0.01, home=(0.0, 0.0, 0.6), h: float = 1e-3,
                 watchdog: float = 1.0, faults: bool = False, clock=time.perf_counter,
                 position_step: float = 1e-5, angle_step: float = 1.534e-3):
        self.params = _preset(params) if isinstance(params, str) else params
        self.ts = float(ts)
        self.faults_enabled = bool(faults)
        if not (isinstance(watchdog, (int, float)) and not isinstance(watchdog, bool)
                and math.isfinite(watchdog) and watchdog > 0):
            raise ValueError(f"watchdog must be a finite number of seconds > 0, got {watchdog!r}")
        self.watchdog = float(watchdog)
        self.clock = clock
        self._t0 = clock()
        self.step = np.array([position_step, position_step, angle_step, angle_step, position_step])
        self.home = tuple(float(v) for v in home)
        self.crane = SimCrane(self.params, x0=self._rest(self.home), h=h)
        self.base_mass = self.params.M_c
        self.registers: dict[int, list[int]] = {}
        self._clear()

    def _rest(self, home):
        x = np.zeros(NX)
        x[0], x[1], x[4] = home
        return x

    def _clear(self):
        self.mode = 0
        self.t_write = 0.0
        self.watchdog_tripped = False
        self.dropout_until = -1.0
        self.nan_mask = self.nan_count = 0
        self.spike_mask = self.spike_count = 0
        self.spike_size = 0.0
        self.stuck_mask = 0
        self.stuck_values = np.zeros(5)
        self.seq = 0
        self.t_meas = 0.0
        self.q_meas = np.zeros(5)
        self.t_fault = float("nan")
        self.t_safe = float("nan")
        self._fault_armed = False
        self._sample(self.now(), force=True)

    def now(self) -> float:
        return self.clock() - self._t0

    def restart(self) -> None:
        """Start the rig's clock now (the plant at rest where it is)."""
        self._t0 = self.clock()
        self.crane.t = 0.0
        self.t_write = 0.0
        self._sample(0.0, force=True)

    @property
    def injected(self) -> bool:
        return bool(self.nan_count or self.spike_count or self.stuck_mask
                    or self.dropout_until > self.crane.t or np.any(self.crane.drive_gain != 1.0))

    # ---- time ------------------------------------------------------------------
    def advance(self) -> float:
        t = self.now()
        if self.watchdog > 0 and not self.watchdog_tripped and t - self.t_write > self.watchdog:
            self.crane.advance_to(max(self.crane.t, self.t_write + self.watchdog))
            self.watchdog_tripped = True
            hold = self.crane.params.M_c * self.crane.params.g / self.crane.full_scale[2]
            self.crane.pwm[:] = 0.0, 0.0, min(hold, 1.0)
        self.crane.advance_to(t)
        return t

    def _sample(self, t, force=False):
        """What the encoders report now (quantised; injected faults applied)."""
        if not force and t < self.dropout_until:
            return
        q = self.crane.q_rig(np.empty(5))
        zero = np.array([0.0, 0.0, math.pi / 2, 0.0, 0.0])
        q = np.round((q - zero) / self.step) * self.step + zero
        served_fault = False
        for i in range(5):
            if self.stuck_mask >> i & 1:
                q[i] = self.stuck_values[i]
        if self.spike_count:
            for i in range(5):
                if self.spike_mask >> i & 1:
                    q[i] += self.spike_size
            self.spike_count -= 1
            served_fault = True
        if self.nan_count:
            for i in range(5):
                if self.nan_mask >> i & 1:
                    q[i] = float("nan")
            self.nan_count -= 1
            served_fault = True
        if (served_fault or self.stuck_mask) and self._fault_armed:
            self.t_fault = t
            self._fault_armed = False
        self.q_meas = q
        self.t_meas = t
        self.seq = (self.seq + 1) & 0xFFFF

    def measure(self) -> None:
        t = self.advance()
        self._sample(t)

    # ---- requests ----------------------------------------------------------------
    def status(self) -> int:
        s = STATUS_SAFE if self.mode else 0
        s |= STATUS_WATCHDOG if self.watchdog_tripped else 0
        s |= STATUS_INJECTED if self.injected else 0
        s |= STATUS_DROPOUT if self.crane.t < self.dropout_until else 0
        return s

    def command(self, pwm=None, mode=None) -> None:
        """Apply a validated command (the caller has checked the values)."""
        t = self.advance()
        if pwm is not None:
            self.crane.pwm[:] = pwm
            self.t_write = t
            self.watchdog_tripped = False
        if mode is not None:
            if mode and not self.mode and math.isnan(self.t_safe):
                self.t_safe = t
            self.mode = mode

    def inject(self, field: int, value) -> None:
        """Apply one validated fault-injection field."""
        t = self.advance()
        self._fault_armed = True
        self.t_fault = self.t_safe = float("nan")
        if field == DROPOUT:
            self.dropout_until = t + value / 1000.0
            self.t_fault = t
        elif field == NAN_MASK:
            self.nan_mask = value
        elif field == NAN_COUNT:
            self.nan_count = value
        elif field == SPIKE_MASK:
            self.spike_mask = value
        elif field == SPIKE_COUNT:
            self.spike_count = value
        elif field == SPIKE_SIZE:
            self.spike_size = float(value[0])
        elif field == STUCK_MASK:
            self.stuck_values = self.q_meas.copy()
            self.stuck_mask = value
        elif field == MASS:
            if value[0] > 0:
                self.crane.set_payload_mass(float(value[0]))
            self.t_fault = t
        elif field == PUSH:
            self.crane.push(value)
            self.t_fault = t
        elif field == DRIVE:
            self.crane.drive_gain[:] = np.asarray(value, dtype=float) / 100.0
            self.t_fault = t
        elif field == RESET:
            if value:
                if self.crane.params.M_c != self.base_mass:
                    self.crane.set_payload_mass(self.base_mass)
                self.crane.reset(self._rest(self.home))
                self.crane.t = t
                self._clear()
                self.t_write = t  # the watchdog counts from the reset
        elif field == HOME:
            if not self.home_ok(value):
                raise ValueError("home outside the travel")
            self.home = tuple(float(v) for v in value)

    def home_ok(self, value) -> bool:
        lim = self.params.limits
        return bool(lim.x[0] <= value[0] <= lim.x[1] and lim.y[0] <= value[1] <= lim.y[1]
                    and lim.R[0] <= value[2] <= lim.R[1])


def check_inject(field: int, value) -> bool:
    """Is ``value`` in range for fault-injection ``field``?"""
    if field in (NAN_MASK, SPIKE_MASK, STUCK_MASK):
        return 0 <= value <= 31
    if field in (DROPOUT,):
        return 0 <= value <= 60000
    if field in (NAN_COUNT, SPIKE_COUNT):
        return 0 <= value <= 10000
    if field == RESET:
        return value in (0, 1)
    if field == DRIVE:
        return all(0 <= v <= 200 for v in value)
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)):
        return False
    if field == SPIKE_SIZE:
        return abs(v[0]) <= 10.0
    if field == MASS:
        return v[0] == 0 or 0.05 <= v[0] <= 50.0
    if field == PUSH:
        return bool(np.all(np.abs(v) <= 50.0))
    if field == HOME:
        return v[2] > 0
    return False


class RigServer:
    """The Modbus TCP front of a :class:`RigState`."""

    def __init__(self, state: RigState, host: str = "127.0.0.1", port: int = 5020,
                 allow=(), max_connections: int = MAX_CONNECTIONS,
                 idle_timeout: float = IDLE_TIMEOUT, reset_on_control: bool = False):
        self.state = state
        self.reset_on_control = bool(reset_on_control)
        self._released = None  # rig time the last controlling client left
        self.host, self.port = host, int(port)
        self.fields = dict(FIELDS)
        if state.faults_enabled:
            self.fields.update(INJECT_FIELDS)
        self.rejected = 0
        self.server = None
        self.allow = {str(a) for a in allow}
        if not (isinstance(max_connections, int) and max_connections >= 1):
            raise ValueError(f"max_connections must be an integer >= 1, got {max_connections!r}")
        if not (isinstance(idle_timeout, (int, float)) and math.isfinite(idle_timeout)
                and idle_timeout > 0):
            raise ValueError(f"idle_timeout must be a finite number of seconds > 0, got "
                             f"{idle_timeout!r}")
        self.max_connections, self.idle_timeout = max_connections, float(idle_timeout)
        self.connections: set = set()
        self.controller = None  # the connection that holds control (writes), or None

    def allowed(self, peer: str) -> bool:
        """Whether a client at address ``peer`` may connect: loopback always, others only
        when listed in ``allow`` (or ``allow`` holds ``"any"``)."""
        import ipaddress

        try:
            if ipaddress.ip_address(peer.split("%")[0]).is_loopback:
                return True
        except ValueError:
            return False
        return "any" in self.allow or peer in self.allow

    def may_write(self, conn) -> bool:
        """The first connection that writes holds control until it closes; the others
        read only (their writes get SERVER_DEVICE_BUSY)."""
        if self.controller is None or self.controller not in self.connections:
            self.controller = conn
            st = self.state
            if (self.reset_on_control and self._released is not None
                    and st.now() - self._released >= st.watchdog):
                # a new run, not the last one reconnecting: the crane at rest at home
                st.inject(RESET, 1)
                st._fault_armed = False
            self._released = None
        return self.controller is conn

    def release(self, conn) -> None:
        """``conn`` closed: if it held control, control is free."""
        self.connections.discard(conn)
        if self.controller is conn:
            self.controller = None
            self._released = self.state.now()

    # ---- decoding ----------------------------------------------------------------
    def _decode(self, kind, regs):
        if kind == "f32":
            return regs_to_f32(regs)
        if kind == "f64":
            return regs_to_f64(regs)
        if kind == "str":
            return regs_to_str(regs)
        return list(regs) if len(regs) > 1 else int(regs[0])

    def _spans(self, address, count):
        """The fields covered by [address, address + count), or None if that range
        splits a field or touches an address outside the map."""
        out, a, end = [], address, address + count
        while a < end:
            if a not in self.fields:
                return None
            n, kind = self.fields[a]
            if a + n > end:
                return None
            out.append((a, n, kind))
            a += n
        return out

    def _fill(self, registers, start):
        """Write the rig's current state into the register image of the block that
        begins at ``start`` (measurement, or command: the command registers read back
        what the rig applies, so a rejected write or a reset shows)."""
        st = self.state
        end = start + len(registers)

        def put(addr, vals):
            if start <= addr and addr + len(vals) <= end:
                registers[addr - start: addr - start + len(vals)] = vals

        if start <= T < end:
            put(T, f64_to_regs([st.t_meas]))
            put(Q, f32_to_regs(st.q_meas))
            put(STATUS, [st.status()])
            put(SEQ, [st.seq])
            put(T_FAULT, f64_to_regs([st.t_fault]))
            put(T_SAFE, f64_to_regs([st.t_safe]))
        if start <= PWM < end:
            put(PWM, f32_to_regs(st.crane.pwm))
            put(MODE, [st.mode])
        if start <= HOME < end:
            put(HOME, f32_to_regs(st.home))

    async def action(self, func_code, start_address, address, count, registers, set_values):
        from pymodbus.constants import ExcCodes

        if func_code not in (3, 4, 16, 23):
            return ExcCodes.ILLEGAL_FUNCTION
        spans = self._spans(address, count)
        if spans is None:
            return ExcCodes.ILLEGAL_ADDRESS
        st = self.state
        if set_values is None:  # a read
            if any(T <= a < MEAS_END for a, _, _ in spans):
                st.measure()
                self._fill(registers, start_address)
            elif any(PWM <= a < CMD_END or a == HOME for a, _, _ in spans):
                st.advance()
                self._fill(registers, start_address)
            return None
        # a write: every field writable and every value valid, or nothing happens
        vals = list(set_values)
        parsed = []
        for a, n, kind in spans:
            if a not in WRITABLE:
                return ExcCodes.ILLEGAL_ADDRESS
            v = self._decode(kind, vals[a - address: a - address + n])
            if a == PWM:
                if not (np.all(np.isfinite(v)) and np.all(np.abs(v) <= 1.0)):
                    return ExcCodes.ILLEGAL_VALUE
            elif a == MODE:
                if v not in (0, 1):
                    return ExcCodes.ILLEGAL_VALUE
            elif not check_inject(a, v) or (a == HOME and not st.home_ok(v)):
                return ExcCodes.ILLEGAL_VALUE
            parsed.append((a, v))
        try:
            pwm = next((v for a, v in parsed if a == PWM), None)
            mode = next((v for a, v in parsed if a == MODE), None)
            if pwm is not None or mode is not None:
                st.command(pwm, mode)
            for a, v in parsed:
                if a not in (PWM, MODE):
                    st.inject(a, v)
        except ValueError:
            return ExcCodes.ILLEGAL_VALUE
        return None

    # ---- serving -----------------------------------------------------------------
    def device(self):
        from pymodbus.simulator import DataType, SimData, SimDevice

        st = self.state
        cfg = [PROTOCOL_VERSION] + str_to_regs(st.params.name, 8) + f32_to_regs([st.ts]) \
            + f32_to_regs(st.crane.full_scale) + [1 if st.faults_enabled else 0]
        data = [SimData(0, values=cfg, datatype=DataType.REGISTERS, readonly=True),
                SimData(T, values=[0] * (MEAS_END - T), datatype=DataType.REGISTERS, readonly=True),
                SimData(PWM, values=[0] * (CMD_END - PWM), datatype=DataType.REGISTERS)]
        if st.faults_enabled:
            data.append(SimData(DROPOUT, values=[0] * (INJECT_END - DROPOUT),
                                datatype=DataType.REGISTERS))
        return SimDevice(id=0, simdata=data, action=self.action)

    def _make_server(self):
        from pymodbus.server import ModbusTcpServer
        from pymodbus.server.requesthandler import ServerRequestHandler

        outer = self

        class Handler(ServerRequestHandler):
            _frames = b""
            _timer = None

            def connection_made(self, transport) -> None:
                super().connection_made(transport)
                peer = (transport.get_extra_info("peername") or ("",))[0]
                if not outer.allowed(str(peer)):
                    print(f"cranectl rig: refused a connection from {peer} (not allowed; "
                          f"see --allow)", file=sys.stderr, flush=True)
                    transport.close()
                    return
                if len(outer.connections) >= outer.max_connections:
                    print(f"cranectl rig: refused a connection from {peer} "
                          f"({outer.max_connections} open already)", file=sys.stderr,
                          flush=True)
                    transport.close()
                    return
                outer.connections.add(self)
                self._arm()

            def connection_lost(self, exc) -> None:
                outer.release(self)
                if self._timer is not None:
                    self._timer.cancel()
                super().connection_lost(exc)

            def _arm(self):
                if self._timer is not None:
                    self._timer.cancel()
                self._timer = asyncio.get_running_loop().call_later(outer.idle_timeout,
                                                                    self._idle)

            def _idle(self):
                # nothing received for idle_timeout s (an idle client, or a frame that
                # claims more bytes than it sends): the connection is closed
                if self.transport is not None:
                    self.transport.close()

            def _close(self, why):
                outer.rejected += 1
                print(f"cranectl rig: rejected a frame ({why}); closing that connection",
                      file=sys.stderr, flush=True)
                self._frames = b""
                if self.transport is not None:
                    self.transport.close()

            def _refuse(self, frame: bytes, code: int) -> None:
                """Answer ``frame`` with a Modbus exception, without the framer."""
                reply = frame[0:2] + b"\x00\x00\x00\x03" + frame[6:7] \
                    + bytes([frame[7] | 0x80, code])
                if self.transport is not None:
                    self.transport.write(reply)

            def data_received(self, data: bytes) -> None:
                # split the stream into frames here, each MBAP header checked before the
                # framer sees it: a wrong protocol id or a length beyond the Modbus limit
                # closes this connection (in any frame of a segment); a function the map
                # does not document gets ILLEGAL_FUNCTION, a write from a client that
                # does not hold control SERVER_DEVICE_BUSY; the rest goes to pymodbus
                if self not in outer.connections:
                    return
                self._arm()
                buf = self._frames + data
                while len(buf) >= 6:
                    pid = int.from_bytes(buf[2:4], "big")
                    length = int.from_bytes(buf[4:6], "big")
                    if pid != 0 or length < 2 or length + 6 > MAX_FRAME:
                        self._close(f"protocol id {pid}, length {length}")
                        return
                    if len(buf) < 6 + length:
                        break
                    frame, buf = buf[:6 + length], buf[6 + length:]
                    fc = frame[7]
                    if fc not in FUNCTIONS:
                        self._refuse(frame, 1)  # ILLEGAL_FUNCTION
                    elif fc in WRITE_FUNCTIONS and not outer.may_write(self):
                        self._refuse(frame, 6)  # SERVER_DEVICE_BUSY
                    else:
                        super().data_received(frame)
                self._frames = buf

        class Server(ModbusTcpServer):
            def callback_new_connection(self):
                return Handler(self, self.trace_packet, self.trace_pdu, self.trace_connect)

        return Server(self.device(), address=(self.host, self.port))

    async def serve(self, ready=None) -> None:
        self.server = self._make_server()
        await self.server.serve_forever(background=True)
        self.state.restart()
        ticker = asyncio.create_task(self._tick())
        sockets = getattr(self.server.transport, "sockets", None) or []
        if sockets:
            self.port = sockets[0].getsockname()[1]
        if ready is not None:
            ready(self)
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, stop.set)
            except (NotImplementedError, RuntimeError):
                pass
        await stop.wait()
        ticker.cancel()
        await self.server.shutdown()

    async def _tick(self, period: float = 0.02):
        """Keep the plant current between requests (it runs whether or not anyone
        looks), so no request pays for a long catch-up."""
        while True:
            await asyncio.sleep(period)
            self.state.advance()


def serve(preset="chapter", ts: float = 0.01, host: str = "127.0.0.1", port: int = 5020,
          faults: bool = False, home=(0.0, 0.0, 0.6), watchdog: float = 1.0,
          h: float = 1e-3, allow=(), max_connections: int = MAX_CONNECTIONS,
          idle_timeout: float = IDLE_TIMEOUT, reset_on_control: bool = False) -> None:
    """Run the rig server until SIGINT/SIGTERM. Prints one line when it listens."""
    try:
        import pymodbus  # noqa: F401
    except ImportError:
        raise RuntimeError('the rig server needs pymodbus: pip install "cranectl[rig]"') from None
    import logging

    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    state = RigState(preset, ts=ts, home=home, faults=faults, watchdog=watchdog, h=h)

    def ready(srv):
        print(f"cranectl rig: serving preset {state.params.name} at ts={ts} s on "
              f"{srv.host}:{srv.port} (Modbus TCP, protocol {PROTOCOL_VERSION}"
              f"{', fault injection on' if faults else ''})", flush=True)

    asyncio.run(RigServer(state, host, port, allow=allow, max_connections=max_connections,
                          idle_timeout=idle_timeout,
                          reset_on_control=reset_on_control).serve(ready))
