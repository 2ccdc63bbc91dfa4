"""Fault injection against the real rig server process over Modbus TCP on loopback.

Each test runs the real-time loop for a few seconds against ``cranectl rig serve``
started as a subprocess on a free port, injects one fault through the server's
fault-injection registers and checks the reaction, that no exception escaped the loop
and that the result files hold every period up to the end.
"""

import os
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pymodbus")
# one process for the module: its tests share the fault-injection server (a module fixture; spread over
# the xdist processes, each of them started one)
pytestmark = pytest.mark.xdist_group("modbus")

from cranectl.control import PID, AntiSwingPID, Composite  # noqa: E402
from cranectl.plant import preset  # noqa: E402
from cranectl.realtime import RealTimeLoop, RigError, RigMismatch, SafetyLimits  # noqa: E402
from cranectl.realtime.client import ModbusRig  # noqa: E402
from cranectl.realtime.server import regs_to_f32, stop_server_process  # noqa: E402
from cranectl.reference import Circle  # noqa: E402
from cranectl.sim import SimResult  # noqa: E402

import cranectl  # noqa: E402

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
P = preset("chapter")
TS = 0.01
STRONG = dict(kp=(200.0, 200.0, 300.0), kd=(120.0, 60.0, 60.0), ki=(20.0, 20.0, 40.0))
REF = Circle(R_d=0.6, ramp_in=1.0)  # starts at (0, 0.5, 0.6), the server's home


def _serve(*args, no_numba=False):
    env = {**os.environ, "PYTHONPATH": SRC}
    if no_numba:
        env["CRANECTL_NO_NUMBA"] = "1"
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return p


def _port(p) -> int:
    line = p.stdout.readline()
    m = re.search(r"on 127\.0\.0\.1:(\d+) \(Modbus TCP", line)
    assert m, line + p.stderr.read()
    return int(m.group(1))


def _stop(p):
    """End a server process we started, whatever state it is in; close its pipes."""
    stop_server_process(p)


@pytest.fixture(scope="module")
def servers():
    """One server process with fault injection, shared by the tests (each resets it).
    (One process: the plant's compile time is paid once.)"""
    a = _serve("--faults")
    try:
        yield {"faults": (a, _port(a))}
    finally:
        _stop(a)


@pytest.fixture
def own_server():
    """A server process of the test's own (for tests that kill it)."""
    p = _serve("--faults")
    try:
        yield p, _port(p)
    finally:
        _stop(p)


@pytest.fixture
def rig(servers):
    r = ModbusRig("127.0.0.1", servers["faults"][1], preset="chapter", ts=TS)
    r.inject(reset=1)
    yield r
    r.close()


def _ctrl():
    return Composite(PID(ts=TS, u_max=P.limits.u_max, **STRONG), AntiSwingPID(ts=TS))


def _run(rig, out, duration, at=None, limits=None, **fault):
    done = []

    def hook(loop, k, t):  # once, at period `at` or the first one run after it
        if at is not None and k >= at and not done:
            done.append(k)
            rig.inject(**fault)

    loop = RealTimeLoop(rig, _ctrl(), REF, TS, duration, params=P, out=out, hook=hook,
                        limits=limits, handle_signals=False)
    r = loop.run()  # no exception escapes
    _intact(out, r)
    return r


def _intact(out, r):
    """No data lost: the files hold every period the loop ran, the faults as logged."""
    a, b = SimResult.load(out / "run.npz"), SimResult.load(out / "run.csv")
    assert len(a) == len(b) == len(r.result) == r.timing.cycles
    np.testing.assert_array_equal(a["x_w"], b["x_w"])
    assert a.status == r.status
    log = (out / "faults.log").read_text().splitlines()
    assert log == [str(e) for e in r.events]


def _safe_from(res):
    k = int(np.argmax(res["safe"] > 0))
    assert res["safe"][k] == 1
    return k


def _at_rest_and_holding(res, k):
    assert abs(res["x_w_dot"][-1]) < 5e-3 and abs(res["y_w_dot"][-1]) < 5e-3
    assert np.max(np.abs(res["R"][k:] - res["R"][k])) < 0.02  # the load is not dropped


def test_nan_is_a_fault_and_the_safe_state_follows_within_two_periods(rig, tmp_path):
    r = _run(rig, tmp_path, 4.0, at=100, nan_mask=0b00001, nan_count=1)
    res = r.result
    assert r.status.startswith("fault: non-finite measurement of x_w"), r.status
    k = _safe_from(res)
    t_fault, t_safe = rig.fault_times()
    # the cycle that read the NaN sample (the rig's time stamp of it) is the first one in
    # the safe state, and the rig was told so in that cycle's write
    j_fault = int(np.flatnonzero(res["t_meas"] == t_fault)[0])
    assert j_fault == k and res.time[k] > 1.0
    assert res["t_meas"][k] <= t_safe, (t_fault, t_safe)
    assert k + 1 == len(res) or t_safe < res["t_meas"][k + 1], (t_fault, t_safe)
    _at_rest_and_holding(res, k)


def test_spike_is_an_implausible_jump(rig, tmp_path):
    # 0.3 m in one sample: implausible however late the loop ran (v_max 1 m/s)
    r = _run(rig, tmp_path, 3.0, at=100, spike_mask=0b00010, spike_size=-0.3, spike_count=1)
    assert "implausible jump of y_w" in r.status, r.status
    _at_rest_and_holding(r.result, _safe_from(r.result))


def test_short_dropout_is_tolerated_a_long_one_is_a_fault(rig, tmp_path):
    # 25 ms: the next two or three reads (the loop never reads faster than the period)
    r = _run(rig, tmp_path / "short", 1.5, at=100, dropout_ms=25)
    assert r.status == "ok" and r.events == []  # at most 3 in a row: tolerated
    res = r.result
    seen = (res["fresh"] == 0) & (res.time > 1.0) & (res.time <= 1.0 + 0.025 + 0.01)
    assert 1 <= np.sum(seen) <= 3  # the dropout was seen, counted and held over
    r = _run(rig, tmp_path / "long", 3.0, at=100, dropout_ms=400)
    assert "4 samples in a row missing" in r.status, r.status
    res = r.result
    k = _safe_from(res)
    # the fourth missing sample in a row (max_stale = 3) is the fault, inside the dropout
    assert np.all(res["fresh"][k - 3:k + 1] == 0) and res["fresh"][k - 4] == 1
    assert 1.0 < res.time[k] < 1.4


def test_stuck_encoder_is_detected(rig, tmp_path):
    r = _run(rig, tmp_path, 5.0, at=150, stuck_mask=0b00001)
    assert "x_w encoder stuck or axis jammed" in r.status, r.status


def test_saturation_held_for_seconds_is_an_overload(rig, tmp_path):
    # the rail's drive loses 80 % of its force: the command saturates and stays there
    lim = SafetyLimits.for_params(P, saturation_time=1.5)
    r = _run(rig, tmp_path, 5.0, at=50, limits=lim, drive=[20, 100, 100])
    assert re.search(r"F_x saturated at 40 N for 1\.[5-9]\d s \(overload\)", r.status), r.status
    res = r.result
    k = _safe_from(res)
    held = (res.time > res.time[k] - 1.45) & (res.time < res.time[k])
    assert np.all(res["sat_x"][held] == 1)  # held, logged every sample, not hidden


def _held(rig):
    """The rig reset and its load held at rest at home (the hoist's PWM balancing the
    payload's weight, what the rig's watchdog also applies) until the loop's first write:
    every run starts from the same state, however long the loop takes to start (without
    it the load falls freely from the reset on, for as long as compiling and connecting
    take, and the hoist's transient, with it the forces the test compares, depends on
    that time)."""
    rig.inject(reset=1)
    rig.write(np.array([0.0, 0.0, P.M_c * P.g / rig.info.full_scale[2]]))


def test_payload_mass_change_is_absorbed_without_a_fault(rig, tmp_path):
    runs = {}
    for mass in (2.0, 0.0):  # 0: the mass unchanged, the same run otherwise
        _held(rig)
        runs[mass] = _run(rig, tmp_path / f"m{mass}", 2.5, at=100, mass=mass)
    r, same = runs[2.0], runs[0.0]
    res = r.result
    assert r.status == "ok" and r.events == []
    assert same.status == "ok" and same.events == []
    assert abs(res["R"][0] - 0.6) < 1e-3 and abs(same.result["R"][0] - 0.6) < 1e-3  # held
    before = res.window(0.5, 1.0)["F_R"].mean()
    after = res.window(2.0)["F_R"].mean()
    # the hoist now holds 2.0 kg instead of 1.3 kg (F_R is negative when holding)
    dW = 0.7 * P.g
    assert after < before - 0.6 * dW, (before, after)
    # and that is the heavier payload, not the hoist's own transient (its integral still
    # winding up, about 4 N of the drop): against the run with the mass unchanged
    a0 = same.result.window(2.0)["F_R"].mean()
    assert 0.5 * dW < a0 - after < dW, (after, a0)
    assert np.max(np.abs(res["R"] - res["R_ref"])) < 0.05


def test_push_on_the_payload_swings_it_and_the_loop_rides_it_out(rig, tmp_path):
    r = _run(rig, tmp_path, 2.0, at=100, push=[1.0, 0.0, 0.0])
    res = r.result
    assert r.status == "ok", r.status
    swing_before = np.max(np.abs(res.window(0.5, 1.0)["alpha"]))
    swing_after = np.max(np.abs(res.window(1.0, 2.0)["alpha"]))
    assert swing_after > 3 * swing_before + 0.01
    assert swing_after < SafetyLimits().swing_max


def _raw(port, payload: bytes, wait=0.3) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=2) as s:
        s.sendall(payload)
        s.settimeout(wait)
        try:
            return s.recv(512)
        except TimeoutError:
            return b"<no reply>"


def test_malformed_oversized_frames_and_bad_writes_are_rejected_and_serving_goes_on(
        servers, rig, tmp_path):
    port = servers["faults"][1]
    from pymodbus.client import ModbusTcpClient

    rig.close()  # the fixture's client (which reset the rig) hands control to this one
    time.sleep(0.2)
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2.0, retries=0)
    assert c.connect()
    mode = c.read_holding_registers(206, count=1, device_id=1).registers[0]
    # writes to unknown or read-only addresses, split values, bad values, bad functions
    assert c.write_registers(150, [1], device_id=1).exception_code == 2
    assert c.write_registers(0, [2], device_id=1).exception_code == 2
    assert c.write_registers(201, [1], device_id=1).exception_code == 2
    nan = list(struct.unpack(">2H", struct.pack(">f", float("nan"))))
    assert c.write_registers(200, nan + [0] * 5, device_id=1).exception_code == 3
    big = list(struct.unpack(">2H", struct.pack(">f", 1.5)))
    assert c.write_registers(200, big + [0] * 5, device_id=1).exception_code == 3
    assert c.write_registers(206, [5], device_id=1).exception_code == 3
    assert c.write_registers(320, [0] * 6, device_id=1).exception_code == 3  # home R = 0
    assert c.read_coils(0, count=8, device_id=1).exception_code == 1
    assert c.read_holding_registers(0, count=125, device_id=1).exception_code == 2
    # a frame that names a length beyond the Modbus limit, one that is too long, garbage,
    # and a truncated frame: each closes only its own connection
    assert _raw(port, b"\x00\x01\x00\x00\xff\xff\x01\x03" + b"x" * 300) == b""
    long_frame = b"\x00\x02\x00\x00" + struct.pack(">H", 300) + b"\x01\x10" + b"\x00" * 298
    assert _raw(port, long_frame) == b""
    assert _raw(port, b"garbage!garbage!garbage!") == b""
    assert _raw(port, b"\x00\x03\x00\x00\x00\x06\x01") == b"<no reply>"
    # the rejected writes changed nothing: pwm_x, pwm_y zero, the mode, home where it was
    # (pwm_R is the watchdog's holding force once nobody has commanded for a second)
    cmd = c.read_holding_registers(200, count=7, device_id=1).registers
    assert cmd[0:4] == [0] * 4 and cmd[6] == mode, cmd
    home = c.read_holding_registers(320, count=6, device_id=1).registers
    np.testing.assert_allclose(regs_to_f32(home), [0.0, 0.5, 0.6], atol=1e-7)  # the CLI's
    c.close()
    assert servers["faults"][0].poll() is None  # the process is still up
    # and the rig keeps serving a real run
    r = _run(rig, tmp_path, 1.0)
    assert r.status == "ok" and r.events == []


def test_client_refuses_a_rig_configured_otherwise(servers):
    port = servers["faults"][1]
    with pytest.raises(RigMismatch, match="preset 'chapter', the loop for 'inteco'"):
        ModbusRig("127.0.0.1", port, preset="inteco", ts=TS)
    with pytest.raises(RigMismatch, match="sample time 0.01 s, the loop runs at 0.001"):
        ModbusRig("127.0.0.1", port, preset="chapter", ts=0.001)
    with pytest.raises(RigError, match="cannot connect"):
        ModbusRig("127.0.0.1", _free_port(), preset="chapter", ts=TS)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_server_binds_loopback_by_default(servers):
    port = servers["faults"][1]
    addrs = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
    addrs -= {"127.0.0.1", "127.0.1.1"}
    if not addrs:
        pytest.skip("no non-loopback address on this machine")
    for a in addrs:
        with pytest.raises(OSError):
            socket.create_connection((a, port), timeout=1).close()
    socket.create_connection(("127.0.0.1", port), timeout=1).close()


def test_rig_process_killed_mid_run(own_server, tmp_path):
    proc, port = own_server
    rig = ModbusRig("127.0.0.1", port, preset="chapter", ts=TS)
    rig.inject(reset=1)

    def hook(loop, k, t):
        if k >= 100 and proc.poll() is None:
            proc.kill()
            proc.wait(10)

    loop = RealTimeLoop(rig, _ctrl(), REF, TS, 3.0, params=P, out=tmp_path, hook=hook,
                        handle_signals=False)
    r = loop.run()
    assert r.status.startswith("fault: connection lost"), r.status
    _intact(tmp_path, r)
    res = r.result
    j = int(np.flatnonzero(res.time >= 1.0 - 1e-9)[0])  # the cycle that killed it
    assert len(res) - 1 - j <= 3  # detected within a few cycles (at most one timeout)
    assert res["safe"][-1] == 1 and res["fresh"][-1] == 0
    rig.close()
