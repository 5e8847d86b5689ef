#!/usr/bin/python3
"""PPO on vsl.VecEnv in one file, CleanRL style (ppo_continuous_action.py), in PyTorch.

    PYTHONPATH=build/python /usr/bin/python3 examples/ppo.py --config configs/default.toml \
        --out runs/py_ppo [--total-steps N] [--seed 1]

It is the C++ trainer's algorithm (agents/ppo.cc, agents/policy.h) with the hyperparameters
of the config's [train] and [agent] tables, so the two can be compared step for step:
separate tanh MLP trunks, orthogonal init, a state-independent Gaussian squashed into the
action bounds by tanh (a = lo + (hi - lo)/2 (tanh(u) + 1), log-prob with the tanh
correction), running observation normalization clipped to +-obs_clip, GAE with the
time-limit bootstrap from V(final_observation), PPO-clip with advantage normalization,
linear warm-up then the configured learning-rate decay. Writes <out>/metrics.csv (the
columns update, steps, episodes, mean_return, mean_throughput_veh_per_h of the C++
trainer's metrics.csv) and <out>/policy.pt: TorchScript with the policy contract of
DESIGN.md section 7 (src/planner/policy.h), which `vsl plan --policy` and `vsl evaluate
--policy` load; the script loads it back through vsl.Policy, the same loader, to check.
"""
import argparse
import csv
import math
import os
import time
import tomllib

import numpy as np
import torch
from torch import nn

import vsl


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/default.toml")
    p.add_argument("--out", default="runs/py_ppo")
    p.add_argument("--seed", type=int, default=None, help="default: train.seed")
    p.add_argument("--total-steps", type=int, default=None, help="default: train.total_steps")
    p.add_argument("--threads", type=int, default=1, help="torch and env threads")
    p.add_argument("--max-minutes", type=float, default=0.0,
                   help="stop (and export) after this much wall time (0: no limit)")
    return p.parse_args()


class RunningMeanStd:
    """Chan et al.'s parallel mean/variance update, as agents/policy.cc's ObsRms."""

    def __init__(self, dim):
        self.mean = np.zeros(dim, np.float64)
        self.var = np.ones(dim, np.float64)
        self.count = 1e-4

    def update(self, x):
        b_mean, b_var, b_count = x.mean(0), x.var(0), x.shape[0]
        delta = b_mean - self.mean
        total = self.count + b_count
        self.mean = self.mean + delta * b_count / total
        m2 = self.var * self.count + b_var * b_count + delta**2 * self.count * b_count / total
        self.var = m2 / total
        self.count = total


def layer(n_in, n_out, gain):
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, gain)
    nn.init.zeros_(lin.bias)
    return lin


def mlp(n_in, sizes, act, head_gain):
    layers, k = [], n_in
    for h in sizes:
        layers += [layer(k, h, math.sqrt(2.0)), act()]
        k = h
    layers.append(layer(k, 1, head_gain))
    return nn.Sequential(*layers)


class Agent(nn.Module):
    def __init__(self, obs_dim, low, high, agent_cfg):
        super().__init__()
        act = nn.Tanh if agent_cfg.get("activation", "tanh") == "tanh" else nn.ReLU
        sizes = agent_cfg.get("hidden_sizes", [64, 64])
        self.actor = mlp(obs_dim, sizes, act, 0.01)
        self.critic = mlp(obs_dim, sizes, act, 1.0)
        self.log_std = nn.Parameter(torch.full((1,), float(agent_cfg.get("log_std_init", -0.5))))
        self.low, self.high = low, high

    def squash(self, u):
        return self.low + 0.5 * (self.high - self.low) * (torch.tanh(u) + 1.0)

    def log_prob(self, u, mean):
        z = (u - mean) * torch.exp(-self.log_std)
        gauss = -0.5 * z.pow(2) - self.log_std - 0.5 * math.log(2 * math.pi)
        # log|da/du| = log((hi - lo)/2) + log(1 - tanh(u)^2), the latter exactly as
        # 2 (log 2 - u - softplus(-2u)).
        jac = math.log(0.5 * (self.high - self.low)) + 2.0 * (
            math.log(2.0) - u - nn.functional.softplus(-2.0 * u))
        return gauss - jac

    def value(self, x):
        return self.critic(x).squeeze(-1)

    def act(self, x):
        mean = self.actor(x).squeeze(-1)
        u = mean + torch.exp(self.log_std) * torch.randn_like(mean)
        return u, self.log_prob(u, mean), self.value(x)

    def evaluate(self, x, u):
        mean = self.actor(x).squeeze(-1)
        entropy = (0.5 + 0.5 * math.log(2 * math.pi) + self.log_std).expand_as(mean)
        return self.log_prob(u, mean), entropy, self.value(x)


class ExportedPolicy(nn.Module):
    """The policy file contract (DESIGN.md section 7): obs [B, d] in m/s -> rho_b [B, 1]."""

    format_version: int
    obs_snapshots: int
    obs_actions: int
    rho_b_min: float
    rho_b_max: float
    obs_clip: float
    config: str
    created_by: str

    def __init__(self, actor, rms, obs_positions_m, low, high, obs_clip, config, created_by,
                 memory=(1, 0)):
        super().__init__()
        self.actor = actor
        self.register_buffer("obs_mean", torch.tensor(rms.mean, dtype=torch.float32))
        self.register_buffer("obs_std", torch.tensor(np.sqrt(rms.var + 1e-8), dtype=torch.float32))
        self.register_buffer("obs_positions_m", torch.tensor(obs_positions_m, dtype=torch.float64))
        self.format_version = 1
        # The row's layout (issue 27): obs = the last obs_snapshots observations, newest
        # first, then the last obs_actions rho_b (the env's VecEnv.obs_snapshots/obs_actions).
        self.obs_snapshots, self.obs_actions = int(memory[0]), int(memory[1])
        self.rho_b_min, self.rho_b_max, self.obs_clip = float(low), float(high), float(obs_clip)
        self.config, self.created_by = config, created_by

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs.float() - self.obs_mean) / self.obs_std, -self.obs_clip,
                        self.obs_clip)
        u = self.actor(x)
        half = 0.5 * (self.rho_b_max - self.rho_b_min)
        return torch.clamp(self.rho_b_min + half * (torch.tanh(u) + 1.0), self.rho_b_min,
                           self.rho_b_max)


def lr_at(train, update, num_updates):
    base, warm = train["learning_rate"], train.get("warmup_updates", 0)
    if update <= warm:
        return base * update / warm
    frac = train.get("lr_final_fraction", 1.0)
    progress = (update - warm) / max(1, num_updates - warm)
    schedule = train.get("lr_schedule", "constant")
    if schedule == "linear":
        return base * (1.0 - (1.0 - frac) * progress)
    if schedule == "cosine":
        return base * (frac + (1.0 - frac) * 0.5 * (1.0 + math.cos(math.pi * progress)))
    return base


def main():
    args = parse_args()
    with open(args.config, "rb") as f:
        cfg = tomllib.load(f)
    train, agent_cfg = cfg["train"], cfg.get("agent", {})
    seed = train["seed"] if args.seed is None else args.seed
    total = train["total_steps"] if args.total_steps is None else args.total_steps
    n_envs, n_steps = train["num_envs"], train["n_steps"]
    batch = n_envs * n_steps
    minibatch = batch // train["minibatches"]
    num_updates = max(1, total // batch)
    gamma, lam = train["gamma"], train["gae_lambda"]
    obs_clip = float(agent_cfg.get("obs_clip", 10.0))
    obs_norm = bool(agent_cfg.get("obs_norm", True))
    torch.manual_seed(seed)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)

    env = vsl.VecEnv(args.config, n_envs, seed=seed, threads=args.threads)
    obs_dim = env.single_observation_space.shape[0]
    low = float(env.single_action_space.low[0])
    high = float(env.single_action_space.high[0])
    agent = Agent(obs_dim, low, high, agent_cfg)
    opt = torch.optim.Adam(agent.parameters(), lr=train["learning_rate"],
                           eps=train.get("adam_eps", 1e-5))
    rms = RunningMeanStd(obs_dim)

    def norm(o):
        if not obs_norm:
            return torch.as_tensor(o, dtype=torch.float32)
        x = (o - rms.mean) / np.sqrt(rms.var + 1e-8)
        return torch.as_tensor(np.clip(x, -obs_clip, obs_clip), dtype=torch.float32)

    obs_buf = torch.zeros(n_steps, n_envs, obs_dim)
    u_buf, logp_buf, rew_buf, val_buf = (torch.zeros(n_steps, n_envs) for _ in range(4))
    done_buf, boot_buf = torch.zeros(n_steps, n_envs), torch.zeros(n_steps, n_envs)

    obs, _ = env.reset(seed=seed)
    if obs_norm:
        rms.update(obs)
    steps, episodes, t0 = 0, 0, time.time()
    out_csv = open(os.path.join(args.out, "metrics.csv"), "w", newline="")
    log = csv.writer(out_csv)
    log.writerow(["update", "steps", "episodes", "mean_return", "mean_throughput_veh_per_h",
                  "policy_loss", "value_loss", "approx_kl", "lr", "steps_per_s", "wall_s"])
    for update in range(1, num_updates + 1):
        lr = lr_at(train, update, num_updates)
        for g in opt.param_groups:
            g["lr"] = lr
        returns, throughput = [], []
        for t in range(n_steps):
            x = norm(obs)
            with torch.no_grad():
                u, logp, v = agent.act(x)
            action = agent.squash(u).clamp(low, high).numpy()
            obs, reward, term, trunc, info = env.step(action)
            steps += n_envs
            obs_buf[t], u_buf[t], logp_buf[t], val_buf[t] = x, u, logp, v
            rew_buf[t] = torch.as_tensor(reward)
            done_buf[t] = torch.as_tensor(term | trunc, dtype=torch.float32)
            throughput.append(info["throughput_veh_per_h"].mean())
            boot = np.zeros(n_envs, np.float32)
            if "final_observation" in info:
                # Time limit: bootstrap from V(final_obs), not from the next episode's start.
                for i in np.nonzero(info["_final_observation"])[0]:
                    if trunc[i] and not term[i]:
                        with torch.no_grad():
                            boot[i] = agent.value(norm(info["final_observation"][i][None]))[0]
                    returns.append(info["final_info"][i]["episode"]["r"])
                    episodes += 1
            boot_buf[t] = torch.as_tensor(boot)
            if obs_norm:
                rms.update(obs)
        # GAE(lambda) with the time-limit bootstrap (agents/rollout_buffer.cc).
        with torch.no_grad():
            next_v = agent.value(norm(obs))
        adv = torch.zeros(n_steps, n_envs)
        last = torch.zeros(n_envs)
        for t in reversed(range(n_steps)):
            nv = next_v if t == n_steps - 1 else val_buf[t + 1]
            nv = torch.where(done_buf[t] > 0, boot_buf[t], nv)
            delta = rew_buf[t] + gamma * nv - val_buf[t]
            last = delta + gamma * lam * (1.0 - done_buf[t]) * last
            adv[t] = last
        ret = adv + val_buf
        b_obs, b_u, b_logp = obs_buf.reshape(batch, -1), u_buf.reshape(-1), logp_buf.reshape(-1)
        b_adv, b_ret = adv.reshape(-1), ret.reshape(-1)
        clip = train["clip_range"]
        for _ in range(train["ppo_epochs"]):
            perm = torch.randperm(batch)
            for s in range(0, batch, minibatch):
                mb = perm[s:s + minibatch]
                new_logp, entropy, v = agent.evaluate(b_obs[mb], b_u[mb])
                log_ratio = new_logp - b_logp[mb]
                ratio = log_ratio.exp()
                a = b_adv[mb]
                if train.get("normalize_advantages", True):
                    a = (a - a.mean()) / (a.std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - clip, 1 + clip)).mean()
                v_loss = 0.5 * (v - b_ret[mb]).pow(2).mean()
                loss = pg + train["vf_coef"] * v_loss - train["ent_coef"] * entropy.mean()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), train["max_grad_norm"])
                opt.step()
                with torch.no_grad():
                    kl = ((ratio - 1) - log_ratio).mean().item()
        wall = time.time() - t0
        log.writerow([update, steps, episodes, np.mean(returns) if returns else float("nan"),
                      np.mean(throughput), pg.item(), v_loss.item(), kl, lr, steps / wall, wall])
        out_csv.flush()
        if update % 10 == 0 or update == num_updates:
            print(f"update {update}/{num_updates} steps {steps} mean_return "
                  f"{np.mean(returns) if returns else float('nan'):.2f} {steps / wall:.0f} steps/s",
                  flush=True)
        if args.max_minutes > 0 and wall > 60 * args.max_minutes:
            print(f"stopping at the time limit: {steps} steps", flush=True)
            break
    out_csv.close()

    path = export_policy(agent, rms if obs_norm else None, env.obs_positions_m, obs_clip,
                         open(args.config).read(), f"examples/ppo.py seed {seed} steps {steps}",
                         os.path.join(args.out, "policy.pt"),
                         memory=(env.obs_snapshots, env.obs_actions))
    policy = vsl.Policy(path)  # the loader of `vsl plan` and `vsl evaluate`: the contract
    print(f"wrote {path}: {policy!r}")


def export_policy(agent, rms, obs_positions_m, obs_clip, config, created_by, path,
                  memory=(1, 0)):
    """Writes the deterministic policy (squashed mean) as TorchScript, atomically.

    memory = (snapshots, actions): the observation row's layout, (1, 0) without memory."""
    if rms is None:  # no observation normalization: the exported module's is the identity
        rms, obs_clip = RunningMeanStd(memory[0] * len(obs_positions_m) + memory[1]), 1e30
    exported = torch.jit.script(ExportedPolicy(agent.actor, rms, obs_positions_m, agent.low,
                                               agent.high, obs_clip, config, created_by,
                                               memory))
    exported.save(path + ".tmp")
    os.replace(path + ".tmp", path)
    return path


if __name__ == "__main__":
    main()
