"""vsl.VecEnv for Stable Baselines 3: its VecEnv API (stable_baselines3.common.vec_env).

    from vsl_sb3 import SB3VecEnv
    env = SB3VecEnv("configs/default.toml", 16, seed=1)
    model = stable_baselines3.PPO("MlpPolicy", env)

SB3's vector env differs from Gymnasium's: reset() returns the observations only;
step_async(actions) + step_wait() return (obs, rewards, dones, infos) with dones =
terminated | truncated and infos a list of one dict per env; on a finished episode the
dict holds "terminal_observation" (the last observation; obs is already the next
episode's first, as in vsl.VecEnv) and "TimeLimit.truncated" (bootstrap from it), and
"episode": {"r", "l"} as SB3's Monitor writes it. The spaces are the single-env ones.

Stable Baselines 3 is not in this project's reachable registries: the adapter is written
against its documented API (SB3 2.x) and subclasses its VecEnv only when it imports;
tests/python/test_sb3.py checks the API without it.
"""
import numpy as np

import vsl

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Base
except ImportError:  # SB3 is not installed: the same methods, without its base class
    _Base = object


class SB3VecEnv(_Base):
    def __init__(self, config, num_envs, seed=0, overrides=None, threads=0):
        self.env = vsl.VecEnv(config, num_envs, seed=seed, overrides=overrides or {},
                              threads=threads)
        obs_space, act_space = self.env.single_observation_space, self.env.single_action_space
        if _Base is not object:
            _Base.__init__(self, num_envs, obs_space, act_space)
        # What SB3's VecEnv.__init__ sets, also when it is not the base.
        self.num_envs = num_envs
        self.observation_space, self.action_space = obs_space, act_space
        self.render_mode = None
        self.reset_infos = [{} for _ in range(num_envs)]
        self._seed = None
        self._actions = None

    def seed(self, seed=None):
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self):
        obs, _ = self.env.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions):
        self._actions = np.asarray(actions, np.float32).reshape(self.num_envs)

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        dones = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        for i in np.nonzero(dones)[0]:
            final = info["final_info"][i]
            infos[i] = {"terminal_observation": info["final_observation"][i],
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                        "episode": {"r": final["episode"]["r"], "l": final["episode"]["l"]}}
        return obs, reward, dones, infos

    def step(self, actions):
        self.step_async(actions)
        return self.step_wait()

    def close(self):
        self.env.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        raise AttributeError(f"vsl envs have no settable attribute {attr_name!r}")

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise AttributeError(f"vsl envs have no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
