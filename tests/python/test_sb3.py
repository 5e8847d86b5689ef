# python/vsl_sb3.py: Stable Baselines 3's VecEnv API over vsl.VecEnv (SB3 not installed:
# the documented API, checked by hand).
import numpy as np

from conftest import DEFAULT, SHORT
from vsl_sb3 import SB3VecEnv


def test_sb3_vec_env_api():
    env = SB3VecEnv(DEFAULT, 2, seed=4, overrides=dict(SHORT))
    assert len(env.observation_space.shape) == 1
    assert env.action_space.shape == (1,)
    env.seed(9)
    obs = env.reset()
    assert obs.shape == (2, env.observation_space.shape[0])
    a = np.full((2, 1), 0.2, np.float32)
    for k in range(3):
        env.step_async(a)
        obs, rewards, dones, infos = env.step_wait()
        assert rewards.shape == (2,) and dones.shape == (2,) and len(infos) == 2
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] and info["episode"]["l"] == 3
        assert info["terminal_observation"].shape == obs[0].shape
    assert env.get_attr("num_envs") == [2, 2]
    assert env.env_is_wrapped(object) == [False, False]
    # seed() then reset() starts the same episodes as vsl.VecEnv.reset(seed=9).
    env.seed(9)
    other = SB3VecEnv(DEFAULT, 2, overrides=dict(SHORT)).env
    np.testing.assert_array_equal(env.reset(), other.reset(seed=9)[0])
    env.close()
