"""The Gymnasium environments: conformance (check_env over every registered id),
seeding, the stated episode distribution, the vectorised environment against the single
one, and controllers and policies in both directions against cranectl's simulation."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from cranectl.control import registry  # noqa: E402
from cranectl.control._base import check_controller  # noqa: E402
from cranectl.interop import ENV_IDS  # noqa: E402
from cranectl.interop import gym_env as G  # noqa: E402
from cranectl.interop.policy import ControllerPolicy, PolicyController  # noqa: E402
from cranectl.plant import CraneModel, preset  # noqa: E402
from cranectl.sim.loop import simulate  # noqa: E402


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_passes_for_every_registered_id(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the recommendations (normalised spaces) only
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def _rollout(env, seed, n=50):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(seed)
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 3) * env.unwrapped.u_max * 0.3)
        out.append(np.append(obs, r))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", ["cranectl/CraneHoist-v0", "cranectl/CraneRealistic-v0"])
def test_the_same_seed_gives_the_same_episode_and_another_another(env_id):
    a, b, c = (_rollout(gym.make(env_id), s) for s in (3, 3, 4))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[-1], c[-1])


def test_reset_draws_from_the_stated_distribution():
    env = G.CraneEnv("chapter", task="hoist")
    nom = preset("chapter")
    m, f, R, gx = [], [], [], []
    for s in range(200):
        env.reset(seed=s)
        p = env.params
        m.append(p.M_c / nom.M_c)
        f.append(p.friction.fv_x / nom.friction.fv_x)
        assert np.isclose(p.friction.fc_R / nom.friction.fc_R, f[-1])
        R.append(env.state[4])
        gx.append(env.reference.goal[0])
    lo, hi = env.line_range
    for v, (a, b) in ((m, (0.7, 1.3)), (f, (0.7, 1.3)), (R, (lo, hi)), (gx, (-0.45, 0.45))):
        v = np.asarray(v)
        assert a <= v.min() and v.max() <= b
        assert v.min() < a + 0.1 * (b - a) and v.max() > b - 0.1 * (b - a)  # spans it
    env = G.CraneEnv("chapter", randomize=False)
    env.reset(seed=5)
    assert env.params == nom


def test_episodes_end_on_the_cranes_limits():
    env = G.CraneEnv("chapter")
    env.reset(seed=0)
    for _ in range(2000):  # full force along +X: the rail runs off its travel
        obs, r, term, trunc, _ = env.step(env.u_max * np.array([1.0, 0.0, 0.0]))
        if term or trunc:
            break
    assert term and not trunc
    assert env.state[0] > env.nominal.limits.x[1] + env.nominal.limits.margin
    assert r == pytest.approx(-G.TERMINAL_COST * env.ts)
    assert env.observation_space.contains(obs)


def test_reward_penalises_error_swing_and_effort():
    env = G.CraneEnv("chapter", randomize=False)
    env.reset(seed=0)
    u_hold = np.array([0.0, 0.0, -env.params.M_c * env.params.g])
    _, r_hold, *_ = env.step(u_hold)
    assert r_hold < 0
    env.reset(seed=0)
    env._x[2] = 0.05  # a swing costs
    _, r_swing, *_ = env.step(u_hold)
    assert r_swing < r_hold - 0.5 * env.ts
    env.reset(seed=0)
    _, r_push, *_ = env.step(u_hold + np.array([30.0, 0.0, 0.0]))  # so does effort
    assert r_push < r_hold


def test_bad_actions_and_arguments_are_refused():
    env = G.CraneEnv("chapter")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="nan"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="'spin'"):
        G.CraneEnv(task="spin")
    with pytest.raises(ValueError, match="nosiy"):
        G.CraneVectorEnv(4, conditions="nosiy")


def test_pwm_wrapper_scales_to_the_force_limits():
    env = G.PWMAction(G.CraneEnv("chapter"))
    assert env.action_space.low.tolist() == [-1.0] * 3
    np.testing.assert_array_equal(env.action(np.array([1.0, -0.5, 2.0])),
                                  np.array([40.0, -20.0, 40.0]))


@pytest.mark.parametrize("task,cond,steps", [("p2p", "ideal", 30), ("hoist", "ideal", 30),
                                             ("hoist", "industrial", 120),
                                             ("p2p", "noisy-delay", 120), ("p2p", "lab", 60)])
def test_vector_env_steps_as_the_single_envs(task, cond, steps):
    n = 5
    venv = G.CraneVectorEnv(n, task=task, conditions=cond)
    envs = [G.CraneEnv(task=task, conditions=cond) for _ in range(n)]
    obs, _ = venv.reset(seed=10)
    for i, e in enumerate(envs):
        np.testing.assert_array_equal(obs[i], e.reset(seed=10 + i)[0])
    rng = np.random.default_rng(0)
    for _ in range(steps):
        U = rng.uniform(-20, 20, (n, 3))
        U[:, 2] -= 12.0
        obs, rew, term, trunc, _ = venv.step(U)
        for i, e in enumerate(envs):
            o, r, t, tr, _ = e.step(U[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r and term[i] == t and trunc[i] == tr


def test_vector_env_resets_a_finished_crane_at_the_next_step():
    venv = G.CraneVectorEnv(2, task="p2p", duration=0.1, settle=0.0)
    venv.reset(seed=0)
    U = np.zeros((2, 3))
    U[:, 2] = -12.0
    taken = 0
    while taken < 100:
        obs, rew, term, trunc, _ = venv.step(U)
        taken += 1
        if trunc.all():
            break
    assert trunc.all() and taken == venv.envs[0].steps
    obs, rew, term, trunc, _ = venv.step(U)
    assert not trunc.any() and np.all(rew == 0.0) and np.all(venv.K == 0)
    np.testing.assert_array_equal(obs[:, 5:10], 0.0)  # at rest again


def test_a_controller_as_a_policy_runs_as_in_simulate():
    env = G.CraneEnv("chapter", task="hoist")
    obs, _ = env.reset(seed=7)
    ctrl = registry.build("pid+antiswing", ts=env.ts, u_max=env.u_max)
    pol = ControllerPolicy(ctrl)
    xs = [env.state]
    for _ in range(300):
        obs, r, term, trunc, _ = env.step(pol(obs))
        xs.append(env.state)
    run = simulate(CraneModel(env.params), registry.build("pid+antiswing", ts=env.ts,
                                                          u_max=env.u_max),
                   env.reference, 300 * env.ts, ts=env.ts, h=env.h)
    np.testing.assert_allclose(np.array(xs), run.states[:301], rtol=0, atol=1e-12)


def test_a_policy_as_a_controller_runs_in_simulate_and_keeps_the_contract():
    ctrl = registry.build("pd+damper", ts=0.01)
    wrapped = PolicyController(ControllerPolicy(registry.build("pd+damper", ts=0.01)),
                               ts=0.01, name="pd+damper-as-policy")
    check_controller(wrapped)
    model = CraneModel("chapter")
    ref = G.CraneEnv("chapter", task="hoist").draw(np.random.default_rng(1))[1].reference
    a = simulate(model, ctrl, ref, 5.0, engine="python")
    b = simulate(model, wrapped, ref, 5.0)
    assert b.status == "ok"
    np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="three finite"):
        PolicyController(lambda obs: np.zeros(2))(0.0, np.zeros(10), ref(0.0))


def _py(code):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


def test_registration_needs_no_import_of_the_environments_and_names_the_extra():
    r = _py("import sys, gymnasium, cranectl.interop as i; i.register_envs(); "
            "i.register_envs(); assert 'cranectl.interop.gym_env' not in sys.modules; "
            "e = gymnasium.make('cranectl/CraneIndustrial-v0'); "
            "print(type(e.unwrapped).__name__, e.unwrapped.nominal.name)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["CraneEnv", "industrial"]
    r = _py("import sys; sys.modules['gymnasium'] = None; import cranectl.interop.gym_env")
    assert r.returncode != 0
    assert r.stderr.strip().splitlines()[-1] == (
        "ImportError: the Gymnasium environments need gymnasium: pip install 'cranectl[gym]'")


def test_make_vec_builds_the_compiled_vector_env():
    venv = gym.make_vec("cranectl/CraneHoist-v0", num_envs=3,
                        vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, G.CraneVectorEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 19) and venv.observation_space.contains(obs)
    obs, rew, term, trunc, _ = venv.step(np.zeros((3, 3)))
    assert rew.shape == (3,) and not term.any()


def test_the_sensor_wrapper_measures_the_state_as_the_rigs_encoders():
    from cranectl.sim.conditions import ENCODER_ANGLE, ENCODER_POSITION, Sensing

    base = G.CraneEnv("chapter", task="hoist")
    env = G.SensedObservation(base)
    obs, _ = env.reset(seed=2)
    true = []
    for _ in range(100):
        obs, *_ = env.step(np.array([15.0, -10.0, -12.0]))
        true.append(base.state)
    for i, step in ((0, ENCODER_POSITION), (2, ENCODER_ANGLE), (4, ENCODER_POSITION)):
        assert np.isclose(obs[i] / step, np.round(obs[i] / step), atol=1e-6)
        assert abs(obs[i] - true[-1][i]) <= 0.5 * step + 1e-12
    # rates estimated from the encoders: near the true ones, not equal to them
    assert 0 < abs(obs[5] - true[-1][5]) < 0.05
    np.testing.assert_array_equal(obs[10:], base._obs[10:])  # the reference passes
    # the same seed, the same noise
    noisy = Sensing(noise_position=1e-3, noise_angle=2e-3)
    a = G.SensedObservation(G.CraneEnv("chapter"), noisy).reset(seed=4)[0]
    b = G.SensedObservation(G.CraneEnv("chapter"), noisy).reset(seed=4)[0]
    c = G.SensedObservation(G.CraneEnv("chapter"), noisy).reset(seed=5)[0]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:5], c[:5])
    with pytest.raises(ValueError, match="Sensing"):
        G.SensedObservation(G.CraneEnv("chapter"), sensing="lab")


@pytest.mark.parametrize("kw,bad", [(dict(ts=0.0), "ts"), (dict(h=float("nan")), "h"),
                                    (dict(settle=-1.0), "settle"),
                                    (dict(line_range=(0.01, 0.5)), "line_range"),
                                    (dict(params="moon"), "moon")])
def test_bad_environment_arguments_are_refused_naming_them(kw, bad):
    with pytest.raises(ValueError, match=bad):
        G.CraneEnv(**kw)
    G.CraneEnv(settle=0.0)  # no settling time is allowed


def test_vector_env_under_conditions_resets_as_the_single_envs():
    """The next-step autoreset under a sensor, a drive and wind: each crane's new episode
    (its noise, gusts and drive state) is the single environment's next one."""
    kw = dict(task="p2p", duration=0.1, settle=0.0, conditions="industrial")
    venv = G.CraneVectorEnv(2, **kw)
    envs = [G.CraneEnv(**kw) for _ in range(2)]
    venv.reset(seed=3)
    for i, e in enumerate(envs):
        e.reset(seed=3 + i)
    U = np.zeros((2, 3))
    U[:, 2] = -12.0
    for _ in range(envs[0].steps):
        obs, *_ = venv.step(U)
        for e in envs:
            e.step(U[0])
    obs, rew, *_ = venv.step(U)  # the autoreset
    for i, e in enumerate(envs):
        np.testing.assert_array_equal(obs[i], e.reset()[0])
    assert not np.array_equal(obs[:, :5], venv.X[:, :5])  # measured, not the true state
    rng = np.random.default_rng(1)
    for _ in range(40):
        U = rng.uniform(-20, 20, (2, 3))
        U[:, 2] -= 12.0
        obs, rew, *_ = venv.step(U)
        for i, e in enumerate(envs):
            o, r, *_ = e.step(U[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r


def test_episode_returns_sum_each_seeds_rewards_and_reset_the_policy():
    from cranectl.interop.gym_env import CraneEnv, episode_returns

    class Hold:
        resets = 0

        def reset(self):
            Hold.resets += 1

        def __call__(self, obs):
            return np.zeros(3, dtype=np.float32)

    env = CraneEnv(task="hoist")
    got = episode_returns(env, Hold, [3, 4])
    want = []
    for s in (3, 4):
        env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(np.zeros(3, dtype=np.float32))
            total += r
            done = term or trunc
        want.append(total)
    np.testing.assert_array_equal(got, want)
    assert Hold.resets == 2 and got[0] != got[1]
