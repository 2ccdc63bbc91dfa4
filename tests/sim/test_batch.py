"""Batch runs: job order, agreement with single runs, metrics rows, errors, and workers
that die with their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from cranectl.plant import CHAPTER
from cranectl.sim import simulate
from cranectl.sim.batch import RunSpec, build_run, run_batch
from tests.processes import survivors


def final_x(res):
    return {"x_w": float(res["x_w"][-1]), "n": len(res)}


JOBS = [RunSpec("pid+antiswing", params=CHAPTER.replace(M_c=m), duration=d, R_d=0.6)
        for m, d in ((1.0, 0.5), (1.6, 0.3), (1.3, 0.7), (2.0, 0.2))]


def test_pool_results_are_in_job_order_and_equal_single_runs():
    pooled = run_batch(JOBS, workers=2, progress=False)
    for spec, res in zip(JOBS, pooled):
        model, ctrl, ref = build_run(spec)
        single = simulate(model, ctrl, ref, spec.duration)
        np.testing.assert_array_equal(res.states, single.states)
        assert res.meta["params"]["M_c"] == spec.params.M_c
    assert [r.meta["job"] for r in pooled] == [0, 1, 2, 3]


def test_metrics_rows_in_order_in_process_and_pooled():
    a = run_batch(JOBS, workers=1, progress=False, metrics=final_x)
    b = run_batch(JOBS, workers=2, progress=False, metrics=final_x)
    assert a == b
    assert [r["n"] for r in a] == [51, 31, 71, 21]


def test_a_failing_job_is_named():
    jobs = [JOBS[0], RunSpec("no-such-controller", duration=0.1)]
    with pytest.raises(RuntimeError, match="batch job 1 failed: .*no-such-controller"):
        run_batch(jobs, workers=2, progress=False)
    with pytest.raises(TypeError, match="job 0 must be a RunSpec"):
        run_batch(["pd"], workers=1)
    with pytest.raises(ValueError, match="workers"):
        run_batch(JOBS, workers=0)


def test_workers_die_with_the_parent(tmp_path):
    """Kill the parent with SIGKILL mid-batch: its workers must go too."""
    script = textwrap.dedent("""
        import multiprocessing as mp, os, signal, sys, threading, time
        from cranectl.sim.batch import RunSpec, run_batch

        def killer():
            time.sleep(2.0)
            while not mp.active_children():
                time.sleep(0.1)
            print(" ".join(str(p.pid) for p in mp.active_children()), flush=True)
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=killer, daemon=True).start()
        run_batch([RunSpec("lqr+i", duration=3000.0) for _ in range(4)], workers=2, progress=False)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, timeout=120)
    assert out.returncode == -signal.SIGKILL, out.stderr
    pids = [int(p) for p in out.stdout.split()]
    assert pids
    alive = survivors(pids)
    assert not alive, f"workers {alive} outlived their parent"



def test_the_progress_bar_moves_per_finished_run(monkeypatch):
    """40 jobs on two workers: one update of 1 per run (not per chunk of runs)."""
    import tqdm.auto

    updates = []

    class Bar:
        def __init__(self, *a, **k):
            pass

        def update(self, n):
            updates.append(n)

        def close(self):
            pass

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    jobs = [RunSpec("pd", duration=0.05) for _ in range(40)]
    run_batch(jobs, workers=2, progress=True, metrics=final_x)
    assert updates == [1] * 40


def test_ctrl_c_during_submit_stops_the_batch_and_its_workers():
    """SIGINT as the pool is being fed (400 tasks): the batch stops with
    KeyboardInterrupt in well under the runs' time, and no worker outlives it."""
    script = textwrap.dedent("""
        import multiprocessing as mp, os, signal, threading, time
        # a suite started in the background inherits SIGINT ignored: restore Python's own
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from cranectl.sim.batch import RunSpec, run_batch

        def interrupt():
            time.sleep(0.3)
            print(" ".join(str(p.pid) for p in mp.active_children()), flush=True)
            print("sent", time.time(), flush=True)
            os.kill(os.getpid(), signal.SIGINT)

        jobs = [RunSpec("lqr+i", duration=3000.0) for _ in range(400)]
        import cranectl._pool as b
        submit = b.ProcessPoolExecutor.submit

        def slow_submit(self, *a, **k):  # make the feeding take long enough to be hit
            time.sleep(0.002)
            return submit(self, *a, **k)

        b.ProcessPoolExecutor.submit = slow_submit
        threading.Thread(target=interrupt, daemon=True).start()
        try:
            run_batch(jobs, workers=2, progress=False)
        except KeyboardInterrupt:
            print("interrupted", time.time(), flush=True)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, timeout=120)
    t_end = time.time()
    lines = out.stdout.splitlines()
    assert lines and lines[-1].startswith("interrupted"), out.stderr
    sent, caught = float(lines[-2].split()[1]), float(lines[-1].split()[1])
    # the runs take minutes: stopping within seconds means they were not waited for
    assert caught - sent < 15 and t_end - caught < 15, (sent, caught, t_end)
    pids = [int(p) for p in lines[0].split()]
    alive = survivors(pids)
    assert not alive, f"workers {alive} outlived the batch"


def test_forked_tasks_share_what_they_close_over_and_run_in_workers():
    """The tasks are closures (not picklable): the workers inherit them by fork; each
    result comes back under its index."""
    from cranectl.sim.batch import can_fork, map_forked

    if not can_fork():
        pytest.skip("processes here do not start by fork")
    big = np.arange(1_000_000, dtype=float)
    tasks = [(lambda k=k: (os.getpid(), float(big[k::7].sum()))) for k in range(7)]
    got = dict(map_forked(tasks, 2))
    assert sorted(got) == list(range(7))
    assert all(got[k][1] == float(big[k::7].sum()) for k in range(7))
    assert os.getpid() not in {pid for pid, _ in got.values()}
    # one worker: here, in order
    assert [i for i, _ in map_forked(tasks, 1)] == list(range(7))


def test_ctrl_c_during_forked_tasks_stops_them_and_their_writing(tmp_path):
    """SIGINT while forked workers write files: map_forked stops with KeyboardInterrupt
    at once, and once it has raised no worker is left to write into a folder the caller
    then removes."""
    script = textwrap.dedent(f"""
        import contextlib, os, shutil, signal, threading, time
        from pathlib import Path
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from cranectl._io import atomic_write
        from cranectl.sim.batch import map_forked

        out = Path({str(tmp_path / "out")!r})
        out.mkdir()

        def writer(k):
            def task():
                n = 0
                while True:  # never ends on its own
                    n += 1
                    atomic_write(out / f"{{k}}.txt", lambda fh: fh.write(str(n) * 1000))
            return task

        def interrupt():
            time.sleep(1.0)
            import multiprocessing as mp
            print(" ".join(str(p.pid) for p in mp.active_children()), flush=True)
            os.kill(os.getpid(), signal.SIGINT)

        threading.Thread(target=interrupt, daemon=True).start()
        try:
            with contextlib.closing(map_forked([writer(k) for k in range(4)], 2)) as done:
                for _ in done:
                    pass
        except KeyboardInterrupt:
            shutil.rmtree(out)
            time.sleep(0.5)
            print("interrupted", out.exists(), flush=True)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, timeout=60)
    lines = out.stdout.splitlines()
    assert lines and lines[-1] == "interrupted False", (out.stdout, out.stderr)
    pids = [int(p) for p in lines[0].split()]
    assert len(pids) == 2
    alive = survivors(pids)
    assert not alive, f"workers {alive} outlived the interrupt"


def test_no_more_workers_than_jobs():
    """Asking for more workers than there are jobs starts one per job, not the number
    asked (which could exhaust the machine): with 3 jobs and 12 asked, the pool has at
    most 3 processes."""
    import multiprocessing as mp

    from cranectl.sim.batch import can_fork, pool_map

    if not can_fork():
        pytest.skip("processes here do not start by fork")
    got = list(pool_map(_children_now, [(os.getpid(),)] * 3, 12))
    n_pool = max(n for _, n in got)
    assert 1 <= n_pool <= 3, n_pool
    assert not mp.active_children()


def _children_now(ppid):
    """How many processes the parent ``ppid`` has now (from /proc), after a pause that
    lets the pool start all it is going to."""
    time.sleep(0.5)

    def parent(d):
        try:
            with open(f"/proc/{d}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[1]
        except OSError:  # ended meanwhile (other tests run processes beside this one)
            return None

    try:
        entries = os.listdir("/proc")
    except OSError:
        pytest.skip("no /proc")
    return len([d for d in entries if d.isdigit() and parent(d) == str(ppid)])


def test_sigterm_to_the_group_stops_the_workers_without_tracebacks():
    """SIGTERM to the whole process group (as a job scheduler sends it): the CLI's
    interrupt handling stops the parent; the workers just stop, and print nothing."""
    script = textwrap.dedent("""
        import contextlib, os, signal, sys, threading, time
        from cranectl.cli import INTERRUPTS
        from cranectl.sim.batch import map_forked

        def long():
            time.sleep(30)
            return 1

        def short():
            return 2

        with INTERRUPTS:
            try:
                with contextlib.closing(map_forked([long, long, short], 2)) as done:
                    threading.Timer(1.5, lambda: os.killpg(0, signal.SIGTERM)).start()
                    for i, r in done:
                        print("done", i, flush=True)
            except KeyboardInterrupt:
                print("parent: interrupted", file=sys.stderr)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=60, start_new_session=True,
                       env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert "parent: interrupted" in p.stderr
    assert "Traceback" not in p.stderr, p.stderr
    assert "Process ForkProcess" not in p.stderr, p.stderr


def test_a_batch_stopped_while_workers_send_results_lets_the_process_exit():
    """Workers killed while sending large results leave half a message in the pool's
    result pipe; the process must still end (its pool's manager thread must not block
    on that message for good, which hangs the interpreter at exit)."""
    script = textwrap.dedent("""
        import contextlib
        import numpy as np
        from cranectl.sim.batch import pool_map

        def big(k):
            return np.ones(4_000_000) * k  # 32 MB: a worker is sending it for a while

        for rep in range(3):
            try:
                with contextlib.closing(pool_map(big, [(k,) for k in range(6)], 2)) as done:
                    for _ in done:
                        raise RuntimeError("stop")
            except RuntimeError:
                pass
        print("done", flush=True)
    """)
    try:
        p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           timeout=90, start_new_session=True,
                           env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    except subprocess.TimeoutExpired:
        pytest.fail("the process did not exit after its stopped batches")
    assert p.returncode == 0, p.stderr
    assert "done" in p.stdout
