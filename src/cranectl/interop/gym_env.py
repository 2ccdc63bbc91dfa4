"""The crane as Gymnasium environments (needs the ``gym`` extra: ``pip install
'cranectl[gym]'``).

:class:`CraneEnv` is one crane under a manoeuvre; :class:`CraneVectorEnv` steps many in
one compiled call. Registered ids (:data:`cranectl.interop.ENV_IDS`):

- ``cranectl/Crane-v0``: the chapter's crane, a point-to-point move at a fixed line;
- ``cranectl/CraneCircle-v0``: the chapter's crane, the chapter's circle (one lap);
- ``cranectl/CraneHoist-v0``: the chapter's crane, a point-to-point move with hoisting;
- ``cranectl/CraneIndustrial-v0``: the industrial preset, point-to-point with hoisting;
- ``cranectl/CraneRealistic-v0``: the chapter's crane, point-to-point with hoisting,
  under the ``industrial`` conditions of :data:`cranectl.sim.conditions.PRESETS`
  (noise, estimated rates, 20 ms delay, drive lag, wind).

Spaces, in physical units (SI):

- observation (19, float64): what the controller measures (the 10 states of
  :data:`cranectl.STATE_NAMES`, through the conditions' sensor if any), then the
  reference's positions, velocities and accelerations of (x_w, y_w, R), named by
  :data:`cranectl.interop.control_sys.CONTROLLER_INPUTS`. Bounds: the divergence range
  of the closed loop (travel plus margin, line, angles) widened by the margin again,
  unbounded rates.
- action (3, float64): the forces ``[F_x, F_y, F_R]`` [N] within the crane's
  ``limits.u_max``; an action beyond them is saturated (as the closed loop saturates),
  a non-finite one refused. ``F_R`` is positive paying out: holding the payload takes
  ``-M_c g``. Use :class:`PWMAction` for actions in [-1, 1].

Reward per step (ts = 0.01 s): ``-ts (|e|^2 / L^2 + (alpha^2 + beta^2) / theta_0^2 +
w_u |u / u_max|^2)`` with ``e`` the position error on (x_w, y_w, R), ``L`` a tenth of
half the rail's travel (0.075 m on the chapter's crane, 1.5 m on the industrial one),
``theta_0 = 0.05`` rad and ``w_u = 0.1``, on the true state after the step. The step
that ends an episode on a limit gets ``-1000 ts``.

Episodes: ``reset(seed=...)`` draws the payload mass ``U(0.7, 1.3)`` times the preset's,
every friction coefficient ``U(0.7, 1.3)`` times the preset's (one factor), the line
length uniformly in ``line_range`` and the goal (point-to-point) uniformly within 60 %
of half the travel on each horizontal axis (and in ``line_range`` when hoisting); the
crane starts at rest at the reference's start. An episode terminates when the state
leaves the closed loop's range (:func:`cranectl.sim.checks.out_of_range`) and is
truncated at the end of the manoeuvre plus a settling time.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._layout import DEFAULT_TS, NX
from ..plant import CraneParams, preset
from ..reference import Circle, PointToPoint
from ..sim.conditions import conditions as _conditions
from . import register_envs
from . import _kernels as IK
from .control_sys import CONTROLLER_INPUTS


def _gym():
    try:
        import gymnasium
    except ImportError:
        raise ImportError("the Gymnasium environments need gymnasium: "
                          "pip install 'cranectl[gym]'") from None
    return gymnasium


gym = _gym()
from gymnasium import spaces  # noqa: E402

TASKS = ("p2p", "circle", "hoist")
#: Reward weights (module docstring).
THETA_0 = 0.05  # rad
W_U = 0.1
TERMINAL_COST = 1000.0  # in units of ts


@dataclass(frozen=True)
class Task:
    """A manoeuvre of one episode: the reference and its number of steps."""

    reference: object
    steps: int


def _bounds(lim) -> np.ndarray:
    from ..sim.loop import _bounds as loop_bounds

    return loop_bounds(lim)


def _line_range(p: CraneParams) -> tuple[float, float]:
    lo, hi = p.limits.R
    return (lo + 0.3 * (hi - lo), lo + 0.6 * (hi - lo))


def _obs_space(p: CraneParams):
    b = _bounds(p.limits)
    m = p.limits.margin
    lo, hi = np.full(len(CONTROLLER_INPUTS), -np.inf), np.full(len(CONTROLLER_INPUTS), np.inf)
    for j, i in enumerate((0, 1, 4, 2, 3)):
        w = m if j < 3 else math.pi - p.limits.angle_max
        lo[i], hi[i] = b[j, 0] - w, b[j, 1] + w
    for a, j in enumerate((0, 1, 2)):  # the reference stays in the travel
        lo[10 + a], hi[10 + a] = b[j, 0], b[j, 1]
    lo[4] = 0.0
    return spaces.Box(lo, hi, dtype=np.float64)


class CraneEnv(gym.Env):
    """One crane under a manoeuvre (module docstring for spaces, reward and episodes).

    ``params``: a preset name or :class:`~cranectl.plant.CraneParams`; ``task``: one of
    :data:`TASKS`; ``conditions``: a name of :data:`cranectl.sim.conditions.PRESETS` (or a
    ``Conditions``); ``ts`` [s] the control step, integrated by RK4 in steps of at most
    ``h`` [s]; ``duration`` [s] of the move (None: 8 s, or 40 s on a crane whose rail
    travel exceeds 5 m, as the industrial preset's),
    followed by ``settle`` [s]; ``line_range`` (lo, hi) [m] of the line length drawn;
    ``randomize`` False keeps the preset's payload and friction.
    """

    metadata = {"render_modes": []}

    def __init__(self, params="chapter", task: str = "p2p", conditions="ideal",
                 ts: float = DEFAULT_TS, h: float = 1e-3, duration: float | None = None,
                 settle: float = 4.0, line_range=None, randomize: bool = True):
        self.nominal = preset(params) if isinstance(params, str) else params
        if not isinstance(self.nominal, CraneParams):
            raise ValueError(f"params must be a preset name or CraneParams, got {params!r}")
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
        for n, v, lo in (("ts", ts, "> 0"), ("h", h, "> 0"), ("settle", settle, ">= 0")):
            if not (isinstance(v, (int, float)) and math.isfinite(v)
                    and (v > 0 or (v == 0 and lo == ">= 0"))):
                raise ValueError(f"{n} must be a finite number {lo} [s], got {v!r}")
        self.task = task
        self.cond = _conditions(conditions)
        self.ts = float(ts)
        self.n_sub = max(1, math.ceil(self.ts / h - 1e-9))
        self.h = self.ts / self.n_sub
        big = self.nominal.limits.x[1] - self.nominal.limits.x[0] > 5.0
        self.duration = float(duration) if duration is not None else (40.0 if big else 8.0)
        self.settle = float(settle)
        self.line_range = tuple(line_range) if line_range is not None else \
            _line_range(self.nominal)
        lo, hi = self.line_range
        R = self.nominal.limits.R
        if not (R[0] <= lo <= hi <= R[1]):
            raise ValueError(f"line_range must lie within the line limits {R}, got "
                             f"{self.line_range!r}")
        self.randomize = bool(randomize)
        lim = self.nominal.limits
        self.u_max = np.asarray(lim.u_max, dtype=float)
        self.action_space = spaces.Box(-self.u_max, self.u_max, dtype=np.float64)
        self.observation_space = _obs_space(self.nominal)
        self.bounds = _bounds(lim)
        L = 0.1 * 0.5 * (lim.x[1] - lim.x[0])
        self.weights = np.array([self.ts, 1.0 / L ** 2, 1.0 / THETA_0 ** 2, W_U])
        self.params = self.nominal
        self.reference = None
        self._x = np.zeros(NX)
        self._obs = np.zeros(len(CONTROLLER_INPUTS))

    # ------------------------------------------------------------------ episodes

    def draw(self, rng: np.random.Generator) -> tuple[CraneParams, Task]:
        """The crane and the manoeuvre of one episode, from ``rng`` (module docstring)."""
        p = self.nominal
        if self.randomize:
            m = rng.uniform(0.7, 1.3)
            f = rng.uniform(0.7, 1.3)
            fr = p.friction
            fr = dataclasses.replace(fr, fc_x=fr.fc_x * f, fv_x=fr.fv_x * f, fc_y=fr.fc_y * f,
                                     fv_y=fr.fv_y * f, fc_R=fr.fc_R * f, fv_R=fr.fv_R * f)
            p = p.replace(M_c=p.M_c * m, friction=fr)
        R0 = float(rng.uniform(*self.line_range))
        lim = p.limits
        if self.task == "circle":
            rad = 0.5 * min(lim.x[1] - lim.x[0], lim.y[1] - lim.y[0]) * 2 / 3
            ref = Circle(radius=rad, omega=0.2, R_d=R0, ramp_in=5.0, laps=1.0, ramp_out=5.0)
            steps = int(round((ref.t_stop + self.settle) / self.ts))
            return p, Task(ref, steps)
        gx = float(rng.uniform(-0.6, 0.6)) * 0.5 * (lim.x[1] - lim.x[0])
        gy = float(rng.uniform(-0.6, 0.6)) * 0.5 * (lim.y[1] - lim.y[0])
        gR = float(rng.uniform(*self.line_range)) if self.task == "hoist" else R0
        ref = PointToPoint(start=(0.0, 0.0, R0), goal=(gx, gy, gR), duration=self.duration,
                           t0=0.5)
        steps = int(round((ref.t_stop + self.settle) / self.ts))
        return p, Task(ref, steps)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.params, task = self.draw(self.np_random)
        self.reference, self.steps = task.reference, task.steps
        self._p = self.params.vector
        self._fr = self.params.friction_vector
        self._tab = self.reference.table(self.steps + 1, self.ts)
        self._k = 0
        x = np.zeros(NX)
        x[:5] = self._tab[0][0]
        self._x = x
        run_seed = int(self.np_random.integers(0, 2 ** 31 - 1))
        self._sensor, self._drive, self._wind = self.cond.for_run(self.params, self.steps + 1,
                                                                  self.ts, run_seed)
        if self._drive is not None:
            self._dp = self._drive.kernel_params(self.ts)
            self._ds = self._drive.initial_state()
        return self._observe(0), {}

    def _observe(self, k):
        rq, rqd, rqdd = (t[k] for t in self._tab)
        IK.observe(self._x, rq, rqd, rqdd, self._obs)
        if self._sensor is not None:
            self._obs[:NX] = self._sensor(self._x)
        return self._obs.copy()

    def step(self, action):
        if self.reference is None:
            raise RuntimeError("call reset() before step()")
        u = np.asarray(action, dtype=float).reshape(-1)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            raise ValueError(f"an action is three finite forces [N], got {action!r}")
        u = np.clip(u, -self.u_max, self.u_max)
        if self._drive is not None:
            from ..sim._kernels import drive_law

            drive_law(self._dp, self._ds, u)
        fp = self._wind[self._k] if self._wind is not None else np.zeros(3)
        k = self._k + 1
        rq, rqd, rqdd = (t[k] for t in self._tab)
        r, bad = IK.crane_step(self._x, u, fp, self._p, self._fr, self.h, self.n_sub, rq, rqd,
                               rqdd, self.bounds, self.u_max, self.weights, self._obs)
        self._k = k
        if self._sensor is not None and not bad:
            self._obs[:NX] = self._sensor(self._x)
        obs = self._obs.copy()
        if bad:  # the state the episode ended in, clipped to what the space holds
            obs = np.clip(np.nan_to_num(obs), self.observation_space.low,
                          self.observation_space.high)
        return obs, float(r), bool(bad), bool(k >= self.steps and not bad), {}

    @property
    def state(self) -> np.ndarray:
        """The crane's true state (a copy)."""
        return self._x.copy()

    @property
    def time(self) -> float:
        return self._k * self.ts


class PWMAction(gym.ActionWrapper):
    """Actions as the rig's PWM in [-1, 1] per axis: force = pwm * u_max (saturated)."""

    def __init__(self, env):
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)

    def action(self, action):
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return a * self.unwrapped.u_max


class SensedObservation(gym.ObservationWrapper):
    """The observation's state through a sensor of the rig: ``sensing`` (a
    :class:`cranectl.sim.conditions.Sensing`; the default is the rig's encoders with
    rates estimated from them) measures the state part of each observation, the
    reference part passes unchanged. Each episode draws its noise from the
    environment's generator (so ``reset(seed=...)`` fixes it) and starts the rate
    estimator afresh."""

    def __init__(self, env, sensing=None, max_steps: int = 100_000):
        super().__init__(env)
        from ..sim.conditions import Sensing

        self.sensing = Sensing() if sensing is None else sensing
        if not isinstance(self.sensing, Sensing):
            raise ValueError(f"sensing must be a cranectl.sim.conditions.Sensing, got "
                             f"{sensing!r}")
        self.max_steps = int(max_steps)
        self._sensor = None

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        n = min(self.max_steps, getattr(base, "steps", self.max_steps) + 1)
        self._sensor = self.sensing.sensor(base.ts, int(base.np_random.integers(0, 2 ** 31 - 1)),
                                           n)
        return self.observation(obs), info

    def observation(self, observation):
        obs = np.array(observation, dtype=np.float64)
        obs[:NX] = self._sensor(obs[:NX])
        return obs


class CraneVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` cranes of :class:`CraneEnv`, stepped in one compiled call
    (:func:`cranectl.interop._kernels.vector_step`; under realistic ``conditions``, the
    sensor, the drive and the wind of ``CraneEnv``,
    :func:`~cranectl.interop._kernels.vector_step_cond`). Crane ``i`` draws its episode
    (crane, manoeuvre, and its noise and gusts) as ``CraneEnv`` does from seed
    ``seed + i``; a crane whose episode ended is reset at the next step (Gymnasium's
    next-step autoreset) and that step's action is ignored."""

    metadata = {"render_modes": [], "autoreset_mode": None}

    def __init__(self, num_envs: int = 64, **kwargs):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        self.metadata = dict(self.metadata,
                             autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
        self.num_envs = num_envs
        self.envs = [CraneEnv(**kwargs) for _ in range(num_envs)]
        e = self.envs[0]
        self.single_observation_space = e.observation_space
        self.single_action_space = e.action_space
        self.observation_space = gym.vector.utils.batch_space(e.observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(e.action_space, num_envs)
        self._rng = [None] * num_envs
        n = num_envs
        self.X = np.zeros((n, NX))
        self.P = np.zeros((n, e.params.vector.size))  # the plant's parameter layouts
        self.FR = np.zeros((n, e.params.friction_vector.size))
        self.K = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.bounds = np.repeat(e.bounds[None], n, axis=0)
        self.umax = np.repeat(e.u_max[None], n, axis=0)
        self.wts = np.repeat(e.weights[None], n, axis=0)
        self.OBS = np.zeros((n, len(CONTROLLER_INPUTS)))
        self.REW = np.zeros(n)
        self.TERM = np.zeros(n, dtype=np.bool_)
        self._done = np.zeros(n, dtype=np.bool_)
        self.RQ = self.RQD = self.RQDD = None
        # the conditions (the same for every crane; each episode draws its own noise and
        # gusts): the drive's and the sensor's kernel states, the wind and noise tables
        cond = e.cond
        self._drive = cond.drive is not None and not cond.drive.is_off
        self._sense = cond.sensing is not None
        self._cond = self._drive or self._sense or (cond.wind is not None
                                                    and not cond.wind.is_off)
        from ..sim import _kernels as SK

        self.DP = cond.drive.kernel_params(e.ts) if self._drive else np.zeros(3)
        self.DS = np.zeros((n, cond.drive.initial_state().size if self._drive else 1))
        self.SP = np.zeros(SK.MEASURE_PARAMS)
        self.SS = np.zeros((n, SK.MEASURE_STATE))
        self.NT = np.ones(n, dtype=np.int64)
        self._noisy = bool(self._sense and cond.sensing.noisy)
        self.FP = self.NOISE = None

    def _reset_one(self, i, seed=None):
        e = self.envs[i]
        e.reset(seed=seed)
        width = self.RQ.shape[1]
        if e.steps + 2 > width:  # a longer episode than the tables hold: widen them
            pad = e.steps + 2 - width
            self.RQ, self.RQD, self.RQDD = (np.concatenate(
                [T, np.repeat(T[:, -1:], pad, axis=1)], axis=1)
                for T in (self.RQ, self.RQD, self.RQDD))
        for T, S in zip((self.RQ, self.RQD, self.RQDD), e._tab):
            T[i, :len(S)] = S
            T[i, len(S):] = S[-1]
        self.X[i] = e._x
        self.P[i], self.FR[i] = e._p, e._fr
        self.K[i], self.steps[i] = 0, e.steps
        if self._cond:
            self._reset_conditions(i, e)
        self.OBS[i] = e._obs  # the first observation, through the sensor if any

    def _reset_conditions(self, i, e):
        """Crane ``i``'s drive and sensor states and its wind and noise tables, from the
        episode ``e`` has just drawn (its sensor has made the first measurement)."""
        width = self.FP.shape[1]
        if e.steps + 2 > width:
            pad = e.steps + 2 - width
            self.FP = np.concatenate([self.FP, np.zeros((self.num_envs, pad, 3))], axis=1)
            self.NOISE = np.concatenate([self.NOISE, np.zeros((self.num_envs, pad, 5))],
                                        axis=1)
        self.FP[i] = 0.0
        if e._wind is not None:
            self.FP[i, :len(e._wind)] = e._wind
        if self._drive:
            self.DS[i] = e._ds
        if self._sense:
            s = e._sensor
            self.SP[:] = s.kernel_params()
            self.SS[i] = s.kernel_state()
            self.NOISE[i, :len(s.noise)] = s.noise
            self.NT[i] = len(s.noise)

    def reset(self, *, seed=None, options=None):
        n = self.num_envs
        seeds = [None] * n if seed is None else \
            [seed + i for i in range(n)] if isinstance(seed, int) else list(seed)
        self.RQ, self.RQD, self.RQDD = (np.zeros((n, 2, 5)) for _ in range(3))
        self.FP, self.NOISE = np.zeros((n, 2, 3)), np.zeros((n, 2, 5))
        for i in range(n):
            self._reset_one(i, seeds[i])
        self._done[:] = False
        return self.OBS.copy(), {}

    def step(self, actions):
        U = np.asarray(actions, dtype=float).reshape(self.num_envs, 3)
        if not np.all(np.isfinite(U)):
            raise ValueError("actions must be finite forces [N]")
        e = self.envs[0]
        if self._cond:
            IK.vector_step_cond(self.X, U, self.P, self.FR, e.h, e.n_sub, self.RQ, self.RQD,
                                self.RQDD, self.K, self.bounds, self.umax, self.wts, self.OBS,
                                self.REW, self.TERM, self._drive, self.DP, self.DS, self.FP,
                                self._sense, self.SP, self.SS, self.NOISE, self.NT,
                                self._noisy)
        else:
            IK.vector_step(self.X, U, self.P, self.FR, e.h, e.n_sub, self.RQ, self.RQD,
                           self.RQDD, self.K, self.bounds, self.umax, self.wts, self.OBS,
                           self.REW, self.TERM)
        rew = self.REW.copy()
        term = self.TERM.copy()
        trunc = (self.K >= self.steps) & ~term
        for i in np.flatnonzero(self._done):  # the next-step autoreset
            self._reset_one(i)
            rew[i], term[i], trunc[i] = 0.0, False, False
        self._done = term | trunc
        obs = self.OBS.copy()
        if term.any():
            sp = self.single_observation_space
            obs[term] = np.clip(np.nan_to_num(obs[term]), sp.low, sp.high)
        return obs, rew, term, trunc, {}


register_envs()

def episode_returns(env, make_policy, seeds) -> np.ndarray:
    """The return of one episode of ``env`` per seed in ``seeds``, each run by a fresh
    ``make_policy()`` (a callable obs -> action; its ``reset()``, if it has one, called
    at the episode's start) until the episode ends or is cut short."""
    out = []
    for s in seeds:
        pol = make_policy()
        obs, _ = env.reset(seed=s)
        if hasattr(pol, "reset"):
            pol.reset()
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(pol(obs))
            total += r
            done = term or trunc
        out.append(total)
    return np.array(out)


__all__ = ["CraneEnv", "CraneVectorEnv", "PWMAction", "SensedObservation", "TASKS",
           "episode_returns",
           "register_envs"]
