"""Who may do what on the rig server: one controlling client (the others read only),
allowed addresses, a connection limit, idle connections closed, only the documented
functions answered and every frame of a segment checked. A real `cranectl rig serve`
process on 127.0.0.1, reached by raw sockets and by the package's client."""

import json
import os
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pymodbus")
# one process for the module: its tests share its rig server (a module fixture; spread over
# the xdist processes, each of them started one)
pytestmark = pytest.mark.xdist_group("rig-access")

from cranectl.realtime import RigError  # noqa: E402
from cranectl.realtime.client import ModbusRig  # noqa: E402
from cranectl.realtime.server import RigServer, RigState, stop_server_process  # noqa: E402

import cranectl  # noqa: E402

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}


@pytest.fixture(scope="module")
def server():
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0",
                          "--faults", "--idle-timeout", "1.5", "--max-connections", "4"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    m = re.search(r"on 127\.0\.0\.1:(\d+) ", p.stdout.readline())
    assert m, p.stderr.read()
    try:
        yield p, int(m.group(1))
    finally:
        stop_server_process(p)


def _frame(tid: int, fc: int, body: bytes, pid: int = 0) -> bytes:
    return struct.pack(">HHHB", tid, pid, len(body) + 2, 1) + bytes([fc]) + body


def _write_pwm(tid: int, pwm=(0.0, 0.0, 0.0), mode: int = 1) -> bytes:
    regs = struct.unpack(">6H", struct.pack(">3f", *pwm)) + (mode,)
    return _frame(tid, 16, struct.pack(">HHB", 200, 7, 14) + struct.pack(">7H", *regs))


def _read(tid: int, addr: int = 100, count: int = 4) -> bytes:
    return _frame(tid, 3, struct.pack(">HH", addr, count))


def _ask(sock, frame: bytes) -> bytes:
    sock.sendall(frame)
    head = sock.recv(7)
    n = struct.unpack(">H", head[4:6])[0]
    body = b""
    while len(body) < n - 1:
        body += sock.recv(n - 1 - len(body))
    return head + body


def _conn(port):
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    return s


def _closed(sock, within: float = 10.0) -> bool:
    sock.settimeout(within)
    try:
        while True:
            d = sock.recv(512)
            if d == b"":
                return True
    except TimeoutError:
        return False
    except ConnectionResetError:
        return True


def test_one_client_controls_the_rig_and_the_others_only_read(server):
    _, port = server
    a, b = _conn(port), _conn(port)
    try:
        ra = _ask(a, _write_pwm(1))
        assert ra[7] == 16, ra  # A writes: it holds control now
        rb = _ask(b, _write_pwm(2, (0.5, 0.0, 0.0), mode=0))
        assert rb[7] == 16 | 0x80 and rb[8] == 6, rb  # SERVER_DEVICE_BUSY
        assert _ask(b, _read(3))[7] == 3  # B reads
        pwm = struct.unpack(">3f", _ask(b, _read(4, 200, 6))[9:21])
        assert pwm[0] == 0.0  # B's write changed nothing
        assert _ask(a, _write_pwm(5))[7] == 16  # A still controls
    finally:
        a.close()
    time.sleep(0.3)
    try:
        assert _ask(b, _write_pwm(6))[7] == 16  # A gone: B may take control
    finally:
        b.close()
    time.sleep(0.3)


def test_the_package_client_names_the_other_controller(server):
    _, port = server
    a = ModbusRig("127.0.0.1", port)
    b = ModbusRig("127.0.0.1", port)
    try:
        a.inject(reset=1)
        with pytest.raises(RigError, match="controlled by another client"):
            b.inject(reset=1)
        with pytest.raises(RigError, match="controlled by another client"):
            b.write([0.0, 0.0, 0.0])
        assert b.read().valid  # reading is allowed
    finally:
        b.close()
        a.close()
    time.sleep(0.3)


@pytest.mark.parametrize("fc", [1, 2, 5, 6, 7, 8, 11, 12, 15, 17, 20, 24, 43])
def test_only_the_documented_functions_are_answered(server, fc):
    _, port = server
    with _conn(port) as s:
        r = _ask(s, _frame(9, fc, b"\x00\x00\x00\x01"))
        assert r[7] == fc | 0x80 and r[8] == 1, r  # ILLEGAL_FUNCTION
        assert _ask(s, _read(10))[7] == 3  # and the connection serves on


def test_a_bad_header_in_a_segments_second_frame_closes_the_connection(server):
    _, port = server
    with _conn(port) as s:
        s.sendall(_read(1) + _frame(2, 3, struct.pack(">HH", 100, 4), pid=7))
        assert _closed(s)  # the bad frame closes the connection, not dropped alone
    with _conn(port) as s:  # the server serves on
        assert _ask(s, _read(3))[7] == 3


def test_a_frame_that_claims_more_than_it_sends_is_closed_when_idle(server):
    _, port = server
    with _conn(port) as s:
        s.sendall(struct.pack(">HHHB", 1, 0, 200, 1) + b"\x03")  # says 200 bytes, sends 2
        assert _closed(s)
    with _conn(port) as s:  # an idle connection too
        assert _closed(s)


def test_connections_beyond_the_limit_are_closed(server):
    _, port = server
    held = [_conn(port) for _ in range(4)]
    try:
        for s in held:
            assert _ask(s, _read(1))[7] == 3
        extra = _conn(port)
        assert _closed(extra, within=3.0)
        extra.close()
    finally:
        for s in held:
            s.close()
    time.sleep(0.3)


def test_a_run_against_a_rig_another_client_controls_records_that_cause(server, tmp_path):
    _, port = server
    a = _conn(port)
    try:
        assert _ask(a, _write_pwm(1))[7] == 16
        keep = time.time()
        p = subprocess.Popen([sys.executable, "-m", "cranectl", "run", "--rig",
                              f"tcp://127.0.0.1:{port}", "--duration", "2", "--quiet",
                              "--no-plot", "--out", str(tmp_path / "o")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        while p.poll() is None:  # keep the controlling connection alive (not idle)
            if time.time() - keep > 0.5:
                _ask(a, _read(2))
                keep = time.time()
            time.sleep(0.05)
        out, err = p.communicate()
    finally:
        a.close()
    assert "Traceback" not in err, err
    status = json.loads((tmp_path / "o" / "run.json").read_text())["status"]
    assert "controlled by another client" in status, status
    assert "non-finite" not in status


def test_a_non_loopback_bind_needs_an_allow_list():
    p = subprocess.run([sys.executable, "-m", "cranectl", "rig", "serve", "--host", "0.0.0.0",
                        "--port", "0"], capture_output=True, text=True, env=ENV, timeout=60)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--allow" in lines[0] and "0.0.0.0" in lines[0], p.stderr


def test_allowed_addresses():
    srv = RigServer(RigState("chapter"), allow=("192.0.2.7",))
    assert srv.allowed("127.0.0.1") and srv.allowed("::1")
    assert srv.allowed("192.0.2.7") and not srv.allowed("192.0.2.8")
    assert RigServer(RigState("chapter"), allow=("any",)).allowed("198.51.100.1")
    assert not RigServer(RigState("chapter")).allowed("198.51.100.1")


def _x_w(sock, tid):
    r = _ask(sock, _read(tid, 104, 10))
    return struct.unpack(">f", r[9:13])[0]


@pytest.mark.parametrize("reset", [False, True])
def test_the_crane_is_reset_for_a_new_controller_only_when_asked(reset):
    args = ["--reset-on-control"] if reset else []
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0",
                          "--watchdog", "0.3", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        m = re.search(r"on 127\.0\.0\.1:(\d+) ", p.stdout.readline())
        assert m, p.stderr.read()
        port = int(m.group(1))
        with _conn(port) as a:
            x0 = _x_w(a, 1)
            for k in range(10):  # drive the trolley for a second
                assert _ask(a, _write_pwm(2 + k, (0.5, 0.0, 0.0), mode=0))[7] == 16
                time.sleep(0.1)
            moved = _x_w(a, 20)
            assert moved - x0 > 0.05
        time.sleep(0.8)  # nobody controls it for longer than the watchdog
        with _conn(port) as b:
            assert _ask(b, _write_pwm(30))[7] == 16  # B takes control
            x = _x_w(b, 31)
        if reset:
            assert abs(x - x0) < 1e-3, (x0, x)
        else:
            assert x - x0 > 0.05, (x0, x)
    finally:
        stop_server_process(p)


def test_the_client_reconnects_once_after_the_rig_closed_it_idle(server):
    _, port = server  # the server closes connections idle for 1.5 s
    rig = ModbusRig("127.0.0.1", port)
    try:
        time.sleep(2.5)  # a long pause (a controller compiling before the first cycle)
        assert rig.read().valid
    finally:
        rig.close()
    time.sleep(0.3)


def test_a_write_refused_just_after_a_reconnection_is_a_missed_command(server, monkeypatch):
    """After a timeout the client reconnects at once; the rig may still hold control for
    its old connection (its close not yet seen): that write is missed, not a fault."""
    from cranectl.realtime import client as C

    _, port = server
    old = _conn(port)  # stands for the client's previous connection, still open
    rig = ModbusRig("127.0.0.1", port)
    try:
        assert _ask(old, _write_pwm(1))[7] == 16
        rig._timed_out()  # what a timeout does: close, reconnect on the next request
        before = rig.timeouts
        rig.write([0.0, 0.0, 0.0])  # refused as busy: counted as missed
        assert rig.timeouts == before + 1
        monkeypatch.setattr(C, "RECONNECT_GRACE", 0.0)
        with pytest.raises(RigError, match="controlled by another client"):
            rig.write([0.0, 0.0, 0.0])
    finally:
        rig.close()
        old.close()
    time.sleep(0.3)
