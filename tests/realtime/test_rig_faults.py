"""`cranectl run` against rigs that fail: a rig server killed mid-run, a TCP peer that is
not a rig, a rig whose answers turn into garbage. Real servers on 127.0.0.1 (a `cranectl
rig serve` process, small standard-library TCP servers), no mocks: the run ends with the
dead-connection fault recorded and every output written, or is refused in one line."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cranectl.sim import SimResult

pytest.importorskip("pymodbus")

import cranectl  # noqa: E402

# the source tree of the cranectl imported here, for the subprocesses: the same code
# (a mutated copy under tools/mutation.py)
SRC = str(Path(cranectl.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}
RUN_FILES = ("run.npz", "run.csv", "run.json", "timing.json", "faults.log", "summary.json")


def _rig_server():
    p = subprocess.Popen([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    m = re.search(r"on 127\.0\.0\.1:(\d+) ", p.stdout.readline())
    assert m, p.stderr.read()
    return p, int(m.group(1))


def _run(port, out, duration=30.0):
    return subprocess.Popen([sys.executable, "-m", "cranectl", "run", "--rig",
                             f"tcp://127.0.0.1:{port}", "--duration", str(duration), "--quiet",
                             "--no-plot", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def _wait_rows(out: Path, rows: int, proc, timeout: float = 90.0) -> None:
    """Until the run's journal holds ``rows`` rows (the run is under way)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if (out / "run.csv").read_text().count("\n") > rows:
                return
        except FileNotFoundError:
            pass
        time.sleep(0.1)
    raise AssertionError("the run did not start")


def _ended_cleanly(proc, out: Path, cause: str):
    stdout, err = proc.communicate(timeout=90)
    assert proc.returncode == 1, (stdout, err)
    assert "Traceback" not in err, err
    for f in RUN_FILES:
        assert (out / f).exists(), f
    status = json.loads((out / "run.json").read_text())["status"]
    assert status.startswith("fault") and re.search(cause, status), status
    assert json.loads((out / "summary.json").read_text())["status"] == status
    assert re.search(cause, (out / "faults.log").read_text())
    r = SimResult.load(out / "run.npz")
    assert r.status == status and len(r) > 20
    return r


class _Listener:
    """A TCP server on 127.0.0.1 handing each connection to ``_serve`` in a thread."""

    def _listen(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(c,), daemon=True).start()

    def close(self):
        self.sock.close()


class _Peer(_Listener):
    """Answers each request with ``answer(request)`` (bytes, or None to close the
    connection)."""

    def __init__(self, answer):
        self.answer = answer
        self._listen()

    def _serve(self, c):
        with c:
            try:
                while data := c.recv(4096):
                    reply = self.answer(data)
                    if reply is None:
                        return
                    c.sendall(reply)
            except OSError:
                pass


def _wrong_tid(req: bytes) -> bytes:
    """A well-formed read answer (zeros) to a Modbus request, with another transaction id."""
    tid = (int.from_bytes(req[0:2], "big") + 1) % 65536
    count = int.from_bytes(req[10:12], "big") if len(req) >= 12 else 1
    pdu = bytes([req[7] if len(req) > 7 else 3, 2 * count]) + bytes(2 * count)
    return tid.to_bytes(2, "big") + b"\0\0" + (len(pdu) + 1).to_bytes(2, "big") + req[6:7] + pdu


class _Proxy(_Listener):
    """Relays a client to a real rig server; after ``good`` answers (counted over all
    connections) each answer is replaced by ``spoil(answer)``."""

    def __init__(self, upstream: int, good: int, spoil):
        self.upstream, self.good, self.spoil = upstream, good, spoil
        self.n = 0
        self._listen()

    def _serve(self, c):
        u = socket.create_connection(("127.0.0.1", self.upstream))

        def up():
            try:
                while d := c.recv(4096):
                    u.sendall(d)
            except OSError:
                pass
            try:  # the client went: so does its connection to the rig
                u.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

        threading.Thread(target=up, daemon=True).start()
        buf = b""
        try:
            while d := u.recv(4096):
                buf += d
                while len(buf) >= 6 and len(buf) >= 6 + int.from_bytes(buf[4:6], "big"):
                    n = 6 + int.from_bytes(buf[4:6], "big")
                    frame, buf = buf[:n], buf[n:]
                    self.n += 1
                    c.sendall(frame if self.n <= self.good else self.spoil(frame))
        except OSError:
            pass
        finally:
            c.close()
            u.close()


def test_run_ends_cleanly_when_the_rig_server_is_killed_mid_run(tmp_path):
    server, port = _rig_server()
    out = tmp_path / "o"
    try:
        run = _run(port, out)
        _wait_rows(out, 100, run)
        os.kill(server.pid, signal.SIGKILL)  # the peer resets the connection
        _ended_cleanly(run, out, "connection lost")
    finally:
        server.kill()
        server.wait()
        server.stdout.close()
        server.stderr.close()


def _http_peer():
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    srv = ThreadingHTTPServer(("127.0.0.1", 0), BaseHTTPRequestHandler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv, srv.server_address[1], srv.shutdown


@pytest.mark.parametrize("kind", ["http", "answers-http-and-closes", "wrong-transaction-id",
                                  "short-answer"])
def test_run_refuses_a_peer_that_is_not_a_rig_in_one_line(tmp_path, kind):
    if kind == "http":
        srv, port, stop = _http_peer()
    else:
        answer = {"answers-http-and-closes": lambda r: b"HTTP/1.0 400 Bad Request\r\n\r\n",
                  "wrong-transaction-id": _wrong_tid,
                  "short-answer": lambda r: r[0:4] + b"\0\x05" + r[6:8] + b"\x02\0\0"}[kind]
        peer = _Peer(answer)
        port, stop = peer.port, peer.close
    out = tmp_path / "o"
    try:
        p = subprocess.run([sys.executable, "-m", "cranectl", "run", "--rig",
                            f"tcp://127.0.0.1:{port}", "--duration", "2", "--quiet",
                            "--no-plot", "--out", str(out)],
                           capture_output=True, text=True, env=ENV, timeout=120)
    finally:
        stop()
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert f"127.0.0.1:{port}" in p.stderr
    assert not out.exists()  # nothing left behind


@pytest.mark.parametrize("spoil, cause", [
    (lambda f: bytes([f[0] ^ 0x55]) + f[1:], "samples in a row missing"),  # another id
    # not a Modbus answer: dropped as no answer, or the connection given up
    (lambda f: f[:6] + b"\xff" * (len(f) - 6), "samples in a row missing|connection lost"),
    (lambda f: b"garbage\r\n", "samples in a row missing|connection lost"),
])
def test_run_ends_cleanly_when_the_rigs_answers_turn_bad_mid_run(tmp_path, spoil, cause):
    server, port = _rig_server()
    proxy = _Proxy(port, good=150, spoil=spoil)  # about 0.75 s of the run
    out = tmp_path / "o"
    try:
        run = _run(proxy.port, out)
        _ended_cleanly(run, out, cause)
    finally:
        proxy.close()
        from cranectl.realtime.server import stop_server_process

        stop_server_process(server)


@pytest.mark.parametrize("bad", ["nan", "-1", "0", "inf"])
def test_rig_serve_refuses_a_watchdog_that_would_never_trip(bad):
    try:
        p = subprocess.run([sys.executable, "-m", "cranectl", "rig", "serve", "--port", "0",
                            f"--watchdog={bad}"], capture_output=True, text=True, env=ENV,
                           timeout=60)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"--watchdog {bad} was accepted: the server ran") from None
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--watchdog" in lines[0] and bad in lines[0], p.stderr


@pytest.mark.parametrize("bad", [float("nan"), -1.0, 0.0, float("inf")])
def test_rig_state_refuses_a_watchdog_that_would_never_trip(bad):
    from cranectl.realtime.server import RigState

    with pytest.raises(ValueError, match="watchdog"):
        RigState("chapter", watchdog=bad)
