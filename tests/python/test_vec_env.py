# vsl.VecEnv: Gymnasium VectorEnv semantics over the C++ traffic env (python/vec_env_binding.cc).
import threading
import time

import numpy as np
import pytest

import vsl
from conftest import DEFAULT, SHORT


def make(n=3, seed=7, **kw):
    return vsl.VecEnv(DEFAULT, n, seed=seed, overrides=dict(SHORT), **kw)


def mid_actions(env):
    space = env.single_action_space
    return np.full(env.num_envs, 0.5 * (space.low[0] + space.high[0]), np.float32)


def test_spaces_and_shapes():
    env = make(n=3)
    # The default config's row: 4 snapshots of the offsets and the last 4 actions (issue 27).
    assert env.obs_row == len(env.obs_positions_m) > 0
    assert (env.obs_snapshots, env.obs_actions) == (4, 4)
    d = env.obs_snapshots * env.obs_row + env.obs_actions
    assert env.single_observation_space.shape == (d,)
    assert env.observation_space.shape == (3, d)
    assert env.single_action_space.shape == (1,)
    assert env.action_space.shape == (3, 1)
    for space in (env.single_observation_space, env.single_action_space):
        assert np.dtype(space.dtype) == np.float32
        assert space.low.shape == space.shape and space.high.shape == space.shape
    lo, hi = env.single_action_space.low[0], env.single_action_space.high[0]
    assert 0 < lo < hi
    assert env.metadata["autoreset_mode"] == "SameStep"
    obs, info = env.reset()
    assert obs.shape == (3, d) and obs.dtype == np.float32 and isinstance(info, dict)
    obs, reward, terminated, truncated, info = env.step(mid_actions(env))
    assert obs.shape == (3, d) and obs.dtype == np.float32
    assert reward.shape == (3,) and reward.dtype == np.float32
    assert terminated.shape == (3,) and terminated.dtype == np.bool_
    assert truncated.shape == (3,) and truncated.dtype == np.bool_
    assert info["throughput_veh_per_h"].shape == (3,) and info["_throughput_veh_per_h"].all()
    np.testing.assert_array_equal(info["episode_step"], [1, 1, 1])
    np.testing.assert_allclose(info["rho_b"], mid_actions(env), rtol=1e-6)
    assert np.all(np.isfinite(obs)) and np.all(reward > 0)
    # Actions of shape (n, 1), as action_space.sample() gives them, are accepted too.
    env.step(mid_actions(env).reshape(3, 1))
    sample = env.single_action_space.sample()
    assert env.single_action_space.contains(sample)


def rollout(env, steps, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs.copy()]
    rng = np.random.default_rng(0)
    lo, hi = env.single_action_space.low[0], env.single_action_space.high[0]
    for _ in range(steps):
        a = rng.uniform(lo, hi, env.num_envs).astype(np.float32)
        obs, reward, _, _, _ = env.step(a)
        out += [obs.copy(), reward.copy()]
    return out


def test_determinism_under_a_seed():
    a = rollout(make(threads=1), 4, seed=11)
    b = rollout(make(threads=0), 4, seed=11)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = rollout(make(), 4, seed=12)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c))
    # reset(seed=None) after the first reset draws the next block of seeds: s + num_envs.
    env = make(n=2, seed=5)
    env.reset()
    nxt, _ = env.reset()
    again, _ = make(n=2).reset(seed=7)
    np.testing.assert_array_equal(nxt, again)


def test_autoreset_puts_the_final_observation_in_info():
    env = make(n=2)
    steps = env.max_episode_steps
    assert steps == 3
    env.reset(seed=3)
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(mid_actions(env))
        if k < steps - 1:
            assert not truncated.any() and "final_observation" not in info
    assert truncated.all() and not terminated.any()
    assert info["_final_observation"].all() and info["_final_info"].all()
    for i in range(2):
        final = info["final_observation"][i]
        assert final.shape == obs[i].shape
        fi = info["final_info"][i]
        assert fi["episode"]["l"] == steps
        assert fi["episode"]["r"] == pytest.approx(info["episode_return"][i])
    # obs is already the first observation of the next episode.
    assert not np.array_equal(info["final_observation"][0], obs[0])
    obs2, _, _, truncated2, info2 = env.step(mid_actions(env))
    assert not truncated2.any() and "final_observation" not in info2
    np.testing.assert_array_equal(info2["episode_step"], [1, 1])


def test_zero_copy_views_equal_the_copies():
    a, b = make(zero_copy=True), make()
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    np.testing.assert_array_equal(oa, ob)
    ra = a.step(mid_actions(a))
    rb = b.step(mid_actions(b))
    for x, y in zip(ra[:4], rb[:4]):
        np.testing.assert_array_equal(x, y)
    assert not ra[0].flags.writeable and rb[0].flags.writeable
    assert not ra[0].flags.owndata


def test_bad_input_raises_value_error_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match="control.interval_s"):
        vsl.VecEnv(DEFAULT, 2, overrides={"control.interval_s": -1.0})
    with pytest.raises(ValueError, match="road.bogus_key"):
        vsl.VecEnv(DEFAULT, 2, overrides={"road.bogus_key": 1})
    bad = tmp_path / "bad.toml"
    text = open(DEFAULT).read() + "\n[bogus]\nwidth_m = 1\n"
    bad.write_text(text)
    line = text.count("\n") - 1  # the unknown table's line, 1-based
    with pytest.raises(ValueError, match=rf"bad.toml:{line}: key 'bogus'"):
        vsl.VecEnv(str(bad), 2)
    with pytest.raises(ValueError, match="no_such.toml"):
        vsl.VecEnv("no_such.toml", 2)
    env = make(n=2)
    env.reset()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.1], np.float32))


def test_step_releases_the_gil():
    # While one thread is inside step() (C++ work of 512 envs), a Python thread must run.
    env = vsl.VecEnv(DEFAULT, 512, seed=0, overrides=dict(SHORT), threads=1)
    env.reset()
    actions = mid_actions(env)
    spans, ticks, stop = [], [], threading.Event()

    def stepper():
        for _ in range(3):
            t0 = time.perf_counter()
            env.step(actions)
            spans.append((t0, time.perf_counter()))
        stop.set()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    t = threading.Thread(target=ticker)
    s = threading.Thread(target=stepper)
    t.start()
    s.start()
    s.join()
    t.join()
    inside = [x for (a, b) in spans for x in ticks if a + 0.002 < x < b - 0.002]
    longest = max(b - a for a, b in spans)
    assert longest > 0.01, "step too short to tell"
    assert len(inside) >= 3, (len(inside), longest)
