#!/usr/bin/python3
"""Throughput of vsl.VecEnv.step from Python against `vsl bench env`, in one run.

    PYTHONPATH=build/python /usr/bin/python3 scripts/bench_python.py \
        [--vsl build/vsl] [--config configs/default.toml] [--envs 64] [--seconds 5]

`vsl bench env` (reset with seed 0, uniformly random actions in the action bounds) runs
before and after; in between, interleaved rounds of the same C++ loop in this process
(vsl.bench_env), of vsl.VecEnv.step (with the C++ bench's action sequence) with the
default arrays (one copy of obs, reward,
terminated, truncated per step) and with zero_copy=True (views of the env's buffers). The
ratios are the medians of the per-round ratios, robust to a shared machine's drifting
load. Prints key=value lines.
"""
import argparse
import math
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


def mt19937_64(seed):
    """std::mt19937_64 (Matsumoto and Nishimura 2000, the 64-bit parameters of C++11)."""
    n, m, mask = 312, 156, (1 << 64) - 1
    lower = (1 << 31) - 1
    upper = ~lower & mask
    mt = [seed & mask]
    for i in range(1, n):
        mt.append((6364136223846793005 * (mt[-1] ^ (mt[-1] >> 62)) + i) & mask)
    while True:
        for i in range(n):
            x = (mt[i] & upper) | (mt[(i + 1) % n] & lower)
            mt[i] = mt[(i + m) % n] ^ (x >> 1) ^ (0xB5026F5AA96619E9 if x & 1 else 0)
        for y in mt:
            y ^= (y >> 29) & 0x5555555555555555
            y ^= (y << 17) & 0x71D67FFFEDA60000
            y ^= (y << 37) & 0xFFF7EEE000000000
            yield (y ^ (y >> 43)) & mask


def to_float32(y):
    """A uint64 rounded once to the nearest float32 (ties to even), as C++ converts it."""
    e = y.bit_length() - 24
    if e <= 0:
        return np.float32(y)
    q, rem, half = y >> e, y & ((1 << e) - 1), 1 << (e - 1)
    if rem > half or (rem == half and q & 1):
        q += 1
    return np.float32(math.ldexp(q, e))


def bench_actions(lo, hi, count):
    """The actions of `vsl bench env` (envs/env_bench.cc): std::uniform_real_distribution<
    float>(lo, hi) on std::mt19937_64(12345), libstdc++'s generate_canonical in float."""
    lo, hi = np.float32(lo), np.float32(hi)
    two64, below1 = np.float32(2.0**64), np.nextafter(np.float32(1), np.float32(0))
    gen = mt19937_64(12345)
    out = np.empty(count, np.float32)
    for k in range(count):
        u = to_float32(next(gen)) / two64
        out[k] = (below1 if u >= 1 else u) * (hi - lo) + lo
    return out


def bench_python(args, zero_copy, seconds, actions):
    env = vsl.VecEnv(args.config, args.envs, seed=0, zero_copy=zero_copy)
    env.reset(seed=0)
    rows = actions.reshape(-1, args.envs)
    steps = 0
    t0 = time.perf_counter()
    while True:
        env.step(rows[steps % len(rows)])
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
    p.add_argument("--max-steps", type=int, default=2000,
                   help="vector steps of generated actions per round (then they repeat)")
    args = p.parse_args()
    # `vsl bench env` itself, before and after (the reference figure, as the README has it).
    cli = [bench_cpp(args)]
    # Then short interleaved rounds in this process: the same C++ loop (vsl.bench_env calls
    # envs::BenchEnvStepsPerSecond, what `vsl bench env` runs), VecEnv.step, and VecEnv.step
    # with zero_copy. On a shared machine the load drifts; rounds of a second or two see
    # about the same load, so the median of the per-round ratios is the robust figure.
    # The Python loop steps with the same actions as the C++ one (the same traffic, the same
    # work: the cost of a step depends on the buffer it designs), generated before timing.
    space = vsl.VecEnv(args.config, 1).single_action_space
    actions = bench_actions(space.low[0], space.high[0], args.envs * args.max_steps)
    cpp, copy, zero = [], [], []
    for _ in range(args.rounds):
        cpp.append(vsl.bench_env(args.config, args.envs, args.round_seconds))
        copy.append(bench_python(args, False, args.round_seconds, actions))
        zero.append(bench_python(args, True, args.round_seconds, actions))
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
