# examples/ppo.py's TorchScript export honours the policy contract: vsl.Policy (the loader
# of `vsl plan` and `vsl evaluate`) accepts it and computes what the PyTorch actor does.
import importlib.util

import numpy as np
import pytest

import vsl
from conftest import DEFAULT, SHORT, SOURCE_DIR

torch = pytest.importorskip("torch")


def load_example():
    spec = importlib.util.spec_from_file_location("ppo", SOURCE_DIR / "examples" / "ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_exported_policy_loads_and_matches_the_actor(tmp_path):
    ppo = load_example()
    env = vsl.VecEnv(DEFAULT, 4, seed=2, overrides=dict(SHORT))
    obs, _ = env.reset()
    d = obs.shape[1]
    lo, hi = float(env.single_action_space.low[0]), float(env.single_action_space.high[0])
    torch.manual_seed(0)
    agent = ppo.Agent(d, lo, hi, {"hidden_sizes": [8, 8]})
    rms = ppo.RunningMeanStd(d)
    rms.update(obs.astype(np.float64))
    path = ppo.export_policy(agent, rms, env.obs_positions_m, 10.0, "cfg", "test",
                             str(tmp_path / "policy.pt"),
                             memory=(env.obs_snapshots, env.obs_actions))
    policy = vsl.Policy(path)
    assert (policy.obs_snapshots, policy.obs_actions) == (env.obs_snapshots, env.obs_actions)
    assert policy.obs_dim == d
    assert list(policy.obs_positions_m) == pytest.approx(env.obs_positions_m)
    assert (policy.rho_b_min, policy.rho_b_max) == pytest.approx((lo, hi))
    with torch.no_grad():
        x = np.clip((obs - rms.mean) / np.sqrt(rms.var + 1e-8), -10, 10)
        mean = agent.actor(torch.as_tensor(x, dtype=torch.float32)).squeeze(-1)
        want = agent.squash(mean).numpy()
    np.testing.assert_allclose(policy(obs), want, rtol=1e-5, atol=1e-7)
