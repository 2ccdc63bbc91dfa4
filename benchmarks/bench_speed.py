"""Speed of the compiled paths against their baselines, measured in the same run.

    python benchmarks/bench_speed.py [--repeat 5]

Prints a table: median wall time of each case over the repeats, and its ratio to the
baseline named in the same block. Compile time is excluded (one warm-up call each).
"""

from __future__ import annotations

import argparse

import numpy as np
from _timing import median_time as timeit  # one warm-up call, then the median


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)

    from scipy.integrate import solve_ivp

    from cranectl.control import PID, AntiSwingPID, Composite
    from cranectl.control.pd_fcmac import PDFCMAC, make_networks
    from cranectl.plant import COMPILED, CraneModel, _kernels
    from cranectl.reference import Circle
    from cranectl.sim import simulate

    if not COMPILED:
        raise SystemExit("Numba is not active (CRANECTL_NO_NUMBA set or numba missing)")
    fast = CraneModel("chapter")
    slow = CraneModel("chapter", kernels=_kernels.PY_KERNELS)
    x0 = np.array([0.0, 0.5, 0.1, -0.05, 0.6, 0, 0, 0, 0, 0])
    u = np.array([0.0, 0.0, -1.3 * 9.81])
    rows = []

    # 1. plant: 1 s of RK4 at h = 1 ms (1000 steps), compiled vs plain Python, vs SciPy
    t_fast = timeit(lambda: fast.step(x0, u, 1e-3, 1000), a.repeat)
    t_slow = timeit(lambda: slow.step(x0, u, 1e-3, 1000), max(1, a.repeat // 2))
    t_ivp = timeit(lambda: solve_ivp(lambda t, x: fast.derivative(t, x, u), (0, 1.0), x0,
                                     method="RK45", rtol=1e-9, atol=1e-12), max(1, a.repeat // 2))
    ref_x = solve_ivp(lambda t, x: fast.derivative(t, x, u), (0, 1.0), x0, method="DOP853",
                      rtol=1e-12, atol=1e-14).y[:, -1]
    err = np.abs(fast.step(x0, u, 1e-3, 1000) - ref_x).max()
    rows += [("plant, 1 s of free swing", "RK4 h=1ms, plain Python (baseline)", t_slow, t_slow),
             ("", "RK4 h=1ms, Numba", t_fast, t_slow),
             ("", f"SciPy RK45 rtol=1e-9 on the compiled f (RK4 error {err:.1e})", t_ivp, t_slow)]

    # 2. closed loop: 100 s of the chapter's circle
    ref = Circle(R_d=0.6)
    kd = np.array([80.0, 80.0, 10.0])
    kp = kd * np.array([5.0, 5.0, 1.0])

    # the per-sample Python loop (engine="python"); the compiled loop: bench_loop.py
    def pid(model):
        return lambda: simulate(model, Composite(PID(kp, kd, kd * np.array([.25, .25, .1])),
                                                 AntiSwingPID()), ref, 100.0, engine="python")

    def fc(model, law):
        return lambda: simulate(model, Composite(PDFCMAC(kp, kd, networks=make_networks(law=law)),
                                                 AntiSwingPID()), ref, 100.0, engine="python")

    t_pid_slow = timeit(pid(slow), 1)
    rows += [("per-sample loop, 100 s simulated", "PID + anti-swing, plain-Python plant (baseline)",
              t_pid_slow, t_pid_slow),
             ("", "PID + anti-swing, Numba plant", timeit(pid(fast), a.repeat), t_pid_slow),
             ("", "PD + FCMAC (4.2) + anti-swing, Numba plant", timeit(fc(fast, "full"), 3), t_pid_slow),
             ("", "PD + FCMAC (4.1) + anti-swing, Numba plant", timeit(fc(fast, "weights"), 3),
              t_pid_slow)]

    # 3. the compensator alone: one forward + learn of the three subsystems
    nets = make_networks(law="full")
    ins = [np.array([0.1, 0.01, 0.05, 0.02, 0.01]), np.array([0.2, -0.01, 0.05, 0.0, 0.01]),
           np.array([0.6, 0.01, 0.02])]
    r = np.array([0.01])

    def step(nets):
        def f():
            for _ in range(1000):
                for n, s in zip(nets, ins):
                    n(s)
                    n.learn(s, r, 0.01)
        return f

    import cranectl.fcmac._fcmac as fc_mod

    kernels, fc_mod._KERNELS = fc_mod._KERNELS, None  # the NumPy reference path
    try:
        t_numpy = timeit(step(make_networks(law="full")), a.repeat)
    finally:
        fc_mod._KERNELS = kernels
    t_full = timeit(step(nets), a.repeat)
    rows += [("compensator, 1000 samples x 3 subsystems", "FCMAC law 4.2, NumPy (baseline)",
              t_numpy, t_numpy),
             ("", "FCMAC law 4.2, Numba single-sample kernels", t_full, t_numpy),
             ("", "FCMAC law 4.1, Numba", timeit(step(make_networks(law="weights")), a.repeat),
              t_numpy),
             ("", "Albus CMAC, 4096 hashed weights",
              timeit(step(make_networks(kind="albus", memory_size=4096)), a.repeat), t_numpy)]

    w = max(len(r[1]) for r in rows)
    print(f"{'block':42s} {'case':{w}s} {'time [ms]':>10s} {'x baseline':>10s}")
    for blk, case, t, base in rows:
        print(f"{blk:42s} {case:{w}s} {1e3 * t:10.2f} {t / base:10.3f}")


if __name__ == "__main__":
    main()
