#!/usr/bin/python3
"""Throughput of vsl.VecEnv.step from Python against `vsl bench env`, in one run.

    PYTHONPATH=build/python /usr/bin/python3 scripts/bench_python.py \
        [--vsl build/vsl] [--config configs/default.toml] [--envs 64] [--seconds 5]

`vsl bench env` (reset with seed 0, uniformly random actions in the action bounds) runs
before and after; in between, interleaved rounds of the same C++ loop in this process
(vsl.bench_env), of vsl.VecEnv.step with the default arrays (one copy of obs, reward,
terminated, truncated per step) and with zero_copy=True (views of the env's buffers). The
ratios are the medians of the per-round ratios, robust to a shared machine's drifting
load. Prints key=value lines.
"""
import argparse
import subprocess
import time

import numpy as np

import vsl


def bench_cpp(args):
    out = subprocess.run([args.vsl, "bench", "env", "--config", args.config, "--envs",
                          str(args.envs), "--seconds", str(args.seconds)],
                         check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("env_steps_per_s="):
            return float(line.split("=", 1)[1])
    raise RuntimeError("vsl bench env printed no env_steps_per_s: " + out)


def bench_python(args, zero_copy, seconds):
    env = vsl.VecEnv(args.config, args.envs, seed=0, zero_copy=zero_copy)
    env.reset(seed=0)
    space = env.single_action_space
    lo, hi = float(space.low[0]), float(space.high[0])
    rng = np.random.default_rng(12345)
    steps = 0
    t0 = time.perf_counter()
    while True:
        env.step(rng.uniform(lo, hi, args.envs).astype(np.float32))
        steps += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return steps * args.envs / elapsed


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vsl", default="build/vsl")
    p.add_argument("--config", default="configs/default.toml")
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--round-seconds", type=float, default=1.0)
    args = p.parse_args()
    # `vsl bench env` itself, before and after (the reference figure, as the README has it).
    cli = [bench_cpp(args)]
    # Then short interleaved rounds in this process: the same C++ loop (vsl.bench_env calls
    # envs::BenchEnvStepsPerSecond, what `vsl bench env` runs), VecEnv.step, and VecEnv.step
    # with zero_copy. On a shared machine the load drifts; rounds of a second or two see
    # about the same load, so the median of the per-round ratios is the robust figure.
    cpp, copy, zero = [], [], []
    for _ in range(args.rounds):
        cpp.append(vsl.bench_env(args.config, args.envs, args.round_seconds))
        copy.append(bench_python(args, zero_copy=False, seconds=args.round_seconds))
        zero.append(bench_python(args, zero_copy=True, seconds=args.round_seconds))
    cli.append(bench_cpp(args))
    med = lambda xs: float(np.median(xs))
    runs = lambda xs: ",".join(f"{x:.6g}" for x in xs)
    ratio = [p / c for p, c in zip(copy, cpp)]
    ratio_zero = [z / c for z, c in zip(zero, cpp)]
    print(f"vsl_bench_env_steps_per_s={runs(cli)}")
    print(f"cpp_env_steps_per_s={med(cpp):.6g}")
    print(f"python_env_steps_per_s={med(copy):.6g}")
    print(f"python_zero_copy_env_steps_per_s={med(zero):.6g}")
    print(f"python_over_cpp={med(ratio):.4g}")
    print(f"python_zero_copy_over_cpp={med(ratio_zero):.4g}")
    print(f"# per round: python/cpp {runs(ratio)}; zero_copy/cpp {runs(ratio_zero)}")
    print(f"# {args.envs} envs, {args.rounds} rounds of {args.round_seconds:g} s, {args.config}")

if __name__ == "__main__":
    main()
