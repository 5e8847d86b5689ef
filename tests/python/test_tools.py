# vsl.analyze, vsl.plan, vsl.evaluate, vsl.Policy against the `vsl` commands.
import json
import subprocess

import numpy as np
import pytest

import vsl
from conftest import DEFAULT, PLANNER, SHORT, SOURCE_DIR

T0 = 1700000000.0


def cli(binary, *args):
    return subprocess.run([binary, *args], capture_output=True, text=True)


@pytest.mark.parametrize("config", ["default.toml", "onelane.toml", "microsim.toml",
                                    "microsim_paper.toml"])
def test_analyze_is_the_command_output(vsl_binary, config):
    path = str(SOURCE_DIR / "configs" / config)
    r = vsl.analyze(path)
    out = cli(vsl_binary, "analyze", "--config", path)
    assert out.returncode == 0, out.stderr
    assert r["text"] == out.stdout
    for line in out.stdout.splitlines():
        key, text = line.split("=", 1)
        if not isinstance(r.get(key), (float, int, str, tuple)):
            continue  # a row (meter_speed_mps=... meter_flow_veh_per_s=...): checked below
        v = r[key]
        # The dict holds the full doubles; the command prints them as %.6g or %.4g (the
        # guard_* flows as %.9g: the shipped microsim configs have the guard on).
        if isinstance(v, float):
            assert text in (f"{v:.6g}", f"{v:.4g}", f"{v:.7g}", f"{v:.9g}"), key
        elif isinstance(v, tuple):
            assert text == f"{v[0]:.6g},{v[1]:.6g}", key
        else:
            assert str(v) == text, key
    assert isinstance(r["controllable"], int)
    rows = [x for x in out.stdout.splitlines() if x.startswith("meter_speed_mps=")]
    assert len(r["meter_table"]) == len(rows)
    assert set(r["meter_table"][0]) >= {"meter_speed_mps", "meter_flow_veh_per_s"}


def test_errors_are_the_command_messages(vsl_binary):
    with pytest.raises(ValueError) as e:
        vsl.analyze(DEFAULT, {"control.interval_s": -1.0})
    out = cli(vsl_binary, "analyze", "--config", DEFAULT, "--set", "control.interval_s=-1.0")
    assert out.returncode == 2
    assert out.stderr == f"vsl analyze: error: {e.value}\n"
    assert "control.interval_s" in str(e.value)


def tse_file(tmp_path):
    # Segment speeds every 500 m; a queue (6 m/s) on [8000, 9000]: a standing bottleneck.
    rows = ["time_s,position_m,speed_mps"]
    for t in (T0, T0 + 60, T0 + 120):
        x = 250.0
        while x < 15000.0:
            rows.append(f"{t:.1f},{x:g},{6.0 if 8000 <= x <= 9000 else 28.0:g}")
            x += 500.0
    p = tmp_path / "tse.csv"
    p.write_text("\n".join(rows) + "\n")
    return str(p)


@pytest.fixture()
def demo_policy(tmp_path):
    p = str(tmp_path / "policy.pt")
    vsl.write_demo_policy(p, [-2000.0 + 250.0 * i for i in range(11)], 0.05, 0.3)
    return p


def test_planner_round_trip(vsl_binary, tmp_path, demo_policy):
    tse = tse_file(tmp_path)
    ours, theirs = tmp_path / "ours.json", tmp_path / "theirs.json"
    r = vsl.plan(PLANNER, tse, policy=demo_policy, now=T0 + 150, out=str(ours),
                 out_profile=str(tmp_path / "ours.csv"))
    out = cli(vsl_binary, "plan", "--policy", demo_policy, "--config", PLANNER, "--tse", tse,
              "--now", f"{T0 + 150:.1f}", "--out", str(theirs), "--out-profile",
              str(tmp_path / "theirs.csv"))
    assert out.returncode == 0, out.stderr
    assert ours.read_text() == theirs.read_text() == r["json"]
    assert (tmp_path / "ours.csv").read_text() == (tmp_path / "theirs.csv").read_text()
    assert r["profile_csv"] == (tmp_path / "ours.csv").read_text()
    assert r["records"] == json.loads(r["json"]) and len(r["records"]) > 0
    assert r["snapshots"] == 3 and r["policy_queries"] >= 1
    slowed = [x for x in r["records"]
              if 5000 < float(x["position"]) < 9000 and float(x["target_speed"]) < 20]
    assert slowed
    lane = r["lanes"][0]
    assert lane["target_mps"].shape == r["grid_x_m"].shape
    # A loaded vsl.Policy plans the same; a constant needs no policy.
    assert vsl.plan(PLANNER, tse, policy=vsl.Policy(demo_policy), now=T0 + 150)["json"] == r["json"]
    assert vsl.plan(PLANNER, tse, controller="constant:0.2", now=T0 + 150)["records"]
    with pytest.raises(ValueError, match="--policy is required"):
        vsl.plan(PLANNER, tse, now=T0 + 150)
    with pytest.raises(ValueError, match="tse.csv"):
        vsl.plan(PLANNER, tse, policy=demo_policy, now=T0 + 100000)
    with pytest.raises(ValueError, match="planner.bogus_m"):
        vsl.plan(PLANNER, tse, policy=demo_policy, now=T0 + 150, overrides={"planner.bogus_m": 1})


def test_policy_loading(tmp_path, demo_policy):
    p = vsl.Policy(demo_policy)
    assert len(p.obs_positions_m) == 11 and p.format_version == 1
    assert (p.rho_b_min, p.rho_b_max) == (0.05, 0.3)
    rho = p(np.full((4, 11), 10.0, np.float32))
    assert rho.shape == (4,) and np.all((rho >= 0.05) & (rho <= 0.3))
    trained = SOURCE_DIR / "checkpoints" / "default" / "policy.pt"
    if trained.exists():
        q = vsl.Policy(str(trained))
        env = vsl.VecEnv(DEFAULT, 2, seed=1, overrides=dict(SHORT))
        assert list(q.obs_positions_m) == pytest.approx(env.obs_positions_m)
        assert (q.obs_snapshots, q.obs_actions) == (env.obs_snapshots, env.obs_actions)
        assert q.obs_dim == env.single_observation_space.shape[0]
        obs, _ = env.reset()
        a = q(obs)
        assert np.all((a >= q.rho_b_min - 1e-9) & (a <= q.rho_b_max + 1e-9))
    garbage = tmp_path / "garbage.pt"
    garbage.write_text("not torchscript")
    with pytest.raises(ValueError, match="garbage.pt"):
        vsl.Policy(str(garbage))
    with pytest.raises(ValueError, match="shape"):
        p(np.zeros((2, 3), np.float32))


def test_evaluate_constant_and_python_policy():
    kw = dict(episodes=2, seed=5, overrides=dict(SHORT))
    (const,) = vsl.evaluate(DEFAULT, "constant:0.15", **kw)
    assert const["controller"] == "constant:0.15" and len(const["episodes"]) == 2
    assert const["throughput_veh_per_h"] > 0
    assert const["line"].startswith("controller=constant:0.15 throughput_veh_per_h=")
    # A Python callable playing the same constant gives the same episodes.
    (pol,) = vsl.evaluate(DEFAULT, "policy", policy=lambda obs: np.full(len(obs), 0.15), **kw)
    assert pol["throughput_veh_per_h"] == pytest.approx(const["throughput_veh_per_h"], rel=1e-6)
    with pytest.raises(ValueError, match="bogus"):
        vsl.evaluate(DEFAULT, "bogus", **kw)
