// Behaviour of TrafficVecEnv: determinism, seeds, same-step autoreset, state round trip,
// reward bookkeeping, clipping, conservation, AV insertion, latency.
#include "envs/traffic_env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "src/design/controllability.h"
#include "src/model/dynamic_zone.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

using testing::LoadEnvConfig;

// A fixed, env-dependent action sequence over the action bounds.
std::vector<float> Actions(const EnvSpec& s, int n, int step) {
  std::vector<float> a(n);
  for (int i = 0; i < n; ++i) {
    const double u = std::fmod(0.37 * (step + 1) + 0.61 * i, 1.0);
    a[i] = static_cast<float>(s.action_low + u * (s.action_high - s.action_low));
  }
  return a;
}

struct Trace {
  std::vector<float> obs, reward, final_obs;
  std::vector<uint8_t> term, trunc;
  std::vector<double> info;
};

void Append(const StepResult& r, Trace* t) {
  t->obs.insert(t->obs.end(), r.obs.begin(), r.obs.end());
  t->reward.insert(t->reward.end(), r.reward.begin(), r.reward.end());
  t->final_obs.insert(t->final_obs.end(), r.final_obs.begin(), r.final_obs.end());
  t->term.insert(t->term.end(), r.terminated.begin(), r.terminated.end());
  t->trunc.insert(t->trunc.end(), r.truncated.begin(), r.truncated.end());
  for (const EnvInfo& i : r.info) {
    for (double v :
         {i.throughput_veh_per_h, i.mean_speed_mps, i.speed_std_mps, i.travel_time_veh_h,
          i.distance_veh_km, i.queue_veh, i.rho_b, static_cast<double>(i.episode_step),
          i.bottleneck_found ? 1.0 : 0.0, i.episode_return, i.buffer_length_m, i.buffer_speed_mps})
      t->info.push_back(v);
  }
}

Trace RunTrace(const EnvConfig& cfg, int n, int threads, uint64_t seed, int steps) {
  TrafficVecEnv env(cfg, n, threads);
  Trace t;
  env.Reset(seed, &t.obs);
  StepResult r;
  for (int k = 0; k < steps; ++k) {
    env.Step(Actions(env.spec(), n, k), &r);
    Append(r, &t);
  }
  return t;
}

template <class T>
bool BitEqual(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

TEST(TrafficEnv, SpecFollowsConfig) {
  const EnvConfig cfg = LoadEnvConfig();
  TrafficVecEnv env(cfg, 2, 1);
  const EnvSpec& s = env.spec();
  // The row: memory_snapshots observations at the offsets, then memory_actions rho_b.
  EXPECT_EQ(s.obs_dim,
            static_cast<int>(cfg.observation.memory.snapshots * cfg.observation.offsets_m.size() +
                             cfg.observation.memory.actions));
  EXPECT_EQ(s.obs_positions_m, cfg.observation.offsets_m);
  EXPECT_EQ(s.action_low, cfg.action.rho_b_min_veh_per_m);
  EXPECT_EQ(s.action_high, cfg.action.rho_b_max_veh_per_m);
  EXPECT_EQ(s.max_episode_steps, static_cast<int>(cfg.episode.duration_s / cfg.control.interval_s));
  EXPECT_EQ(s.control_interval_s, 60.0);
  EXPECT_EQ(s.reward_scale, cfg.reward.scale);
}

TEST(TrafficEnv, IdenticalForAnyThreadCount) {
  // Latency, noise, pings and frontier tracking on, so every stateful part is exercised.
  const EnvConfig cfg = LoadEnvConfig(
      {"observation.latency_s=120", "observation.noise_std_mps=0.5", "episode.duration_s=1200"});
  const Trace a = RunTrace(cfg, 5, 1, 42, 30);
  const Trace b = RunTrace(cfg, 5, 2, 42, 30);
  EXPECT_TRUE(BitEqual(a.obs, b.obs));
  EXPECT_TRUE(BitEqual(a.reward, b.reward));
  EXPECT_TRUE(BitEqual(a.final_obs, b.final_obs));
  EXPECT_TRUE(BitEqual(a.term, b.term));
  EXPECT_TRUE(BitEqual(a.trunc, b.trunc));
  EXPECT_TRUE(BitEqual(a.info, b.info));
  // And a rerun with the same seed is the same run.
  const Trace c = RunTrace(cfg, 5, 0, 42, 30);
  EXPECT_TRUE(BitEqual(a.obs, c.obs));
  EXPECT_TRUE(BitEqual(a.info, c.info));
}

TEST(TrafficEnv, PerEnvSeedIsSeedPlusIndex) {
  const EnvConfig cfg = LoadEnvConfig();
  TrafficVecEnv two(cfg, 2, 1), one(cfg, 1, 1);
  std::vector<float> o2, o1;
  two.Reset(7, &o2);
  one.Reset(8, &o1);
  const int d = two.spec().obs_dim;
  EXPECT_EQ(std::vector<float>(o2.begin() + d, o2.end()), o1);  // env 1 of seed 7 = seed 8
  EXPECT_NE(two.episode_draw(0).initial_density_veh_per_m,
            two.episode_draw(1).initial_density_veh_per_m);
  EXPECT_NE(two.episode_draw(0).demand_level, two.episode_draw(1).demand_level);
  EXPECT_EQ(one.episode_draw(0).demand_level, two.episode_draw(1).demand_level);
}

TEST(TrafficEnv, SameStepAutoresetKeepsFinalObs) {
  const EnvConfig cfg = LoadEnvConfig({"episode.duration_s=300"});  // 5 steps
  TrafficVecEnv env(cfg, 2, 2);
  TrafficVecEnv twin(cfg, 2, 1);  // same run with autoreset off: the finished episode
  twin.SetAutoreset(false);
  std::vector<float> obs, tobs;
  env.Reset(3, &obs);
  twin.Reset(3, &tobs);
  StepResult r, tr;
  const int T = env.spec().max_episode_steps;
  ASSERT_EQ(T, 5);
  for (int k = 0; k < T; ++k) {
    const std::vector<float> a = Actions(env.spec(), 2, k);
    env.Step(a, &r);
    twin.Step(a, &tr);
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(r.terminated[i], 0);
      EXPECT_EQ(r.truncated[i], k == T - 1 ? 1 : 0);
      EXPECT_EQ(r.info[i].episode_step, k + 1);
    }
  }
  // final_obs = last obs of the finished episode; obs = first obs of the next one.
  EXPECT_EQ(r.final_obs, tr.obs);
  EXPECT_NE(r.obs, tr.obs);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(env.road_data(i).t, 0.0);
    EXPECT_EQ(twin.road_data(i).t, 300.0);
    EXPECT_EQ(env.episode_step(i), 0);
  }
  EXPECT_FLOAT_EQ(r.info[0].episode_return, tr.info[0].episode_return);
  // The next step belongs to the new episode.
  env.Step(Actions(env.spec(), 2, 9), &r);
  EXPECT_EQ(r.info[0].episode_step, 1);
  EXPECT_EQ(r.truncated[0], 0);
  EXPECT_FLOAT_EQ(r.info[0].episode_return, r.reward[0]);
  // With autoreset off, stepping a finished env is an error.
  EXPECT_THROW(twin.Step(Actions(env.spec(), 2, 0), &tr), std::logic_error);
}

TEST(TrafficEnv, SaveLoadContinuesBitForBit) {
  const EnvConfig cfg = LoadEnvConfig(
      {"observation.latency_s=180", "observation.noise_std_mps=0.7", "episode.duration_s=600"});
  TrafficVecEnv env(cfg, 3, 2);
  std::vector<float> obs;
  env.Reset(11, &obs);
  StepResult r;
  for (int k = 0; k < 7; ++k) env.Step(Actions(env.spec(), 3, k), &r);  // crosses nothing yet
  const std::string state = env.SaveState();
  Trace a, b;
  for (int k = 7; k < 20; ++k) {  // crosses an autoreset at step 10
    env.Step(Actions(env.spec(), 3, k), &r);
    Append(r, &a);
  }
  TrafficVecEnv other(cfg, 3, 1);
  std::vector<float> o2;
  other.Reset(999, &o2);  // a different state, overwritten by LoadState
  other.LoadState(state);
  for (int k = 7; k < 20; ++k) {
    other.Step(Actions(other.spec(), 3, k), &r);
    Append(r, &b);
  }
  EXPECT_TRUE(BitEqual(a.obs, b.obs));
  EXPECT_TRUE(BitEqual(a.reward, b.reward));
  EXPECT_TRUE(BitEqual(a.final_obs, b.final_obs));
  EXPECT_TRUE(BitEqual(a.trunc, b.trunc));
  EXPECT_TRUE(BitEqual(a.info, b.info));
  // A state of a differently shaped env is rejected.
  TrafficVecEnv wrong(cfg, 2, 1);
  EXPECT_THROW(wrong.LoadState(state), std::runtime_error);
  EXPECT_THROW(other.LoadState(state.substr(0, state.size() / 2)), std::runtime_error);
}

TEST(TrafficEnv, RewardIsProbeDischargeTimesScale) {
  const EnvConfig cfg = LoadEnvConfig({"reward.scale=0.002"});
  TrafficVecEnv env(cfg, 1, 1);
  std::vector<float> obs;
  env.Reset(5, &obs);
  StepResult r;
  for (int k = 0; k < 40; ++k) {
    const double before = env.road_data(0).cum_probe_veh[env.bottleneck_probe()];
    env.Step({0.1f}, &r);
    const double after = env.road_data(0).cum_probe_veh[env.bottleneck_probe()];
    const double veh_per_h = (after - before) / 60.0 * 3600.0;
    EXPECT_NEAR(r.info[0].throughput_veh_per_h, veh_per_h, 1e-9 * (1.0 + veh_per_h));
    EXPECT_EQ(r.reward[0], static_cast<float>(r.info[0].throughput_veh_per_h * 0.002));
  }
  // The probe sits at the zone's downstream end.
  const model::RoadModel& m = env.road_model(0);
  EXPECT_NEAR(m.probe_faces[env.bottleneck_probe()] * m.dx, env.zone_end_m(), 0.5 * m.dx);
  EXPECT_GT(r.info[0].throughput_veh_per_h, 0.0);
}

TEST(TrafficEnv, ActionsAreClipped) {
  const EnvConfig cfg = LoadEnvConfig();
  TrafficVecEnv env(cfg, 3, 1);
  std::vector<float> obs;
  env.Reset(1, &obs);
  StepResult r;
  env.Step({100.0f, -5.0f, 0.2f}, &r);
  EXPECT_EQ(r.info[0].rho_b, cfg.action.rho_b_max_veh_per_m);
  EXPECT_EQ(r.info[1].rho_b, cfg.action.rho_b_min_veh_per_m);
  EXPECT_DOUBLE_EQ(r.info[2].rho_b, static_cast<double>(0.2f));
  EXPECT_THROW(env.Step({NAN, 0.1f, 0.1f}, &r), std::invalid_argument);
  EXPECT_THROW(env.Step({0.1f}, &r), std::invalid_argument);
  // Control off: actions are ignored, rho_b is reported as NaN.
  env.SetControlEnabled(false);
  env.Step({0.1f, 0.1f, 0.1f}, &r);
  EXPECT_TRUE(std::isnan(r.info[0].rho_b));
  EXPECT_TRUE(env.road_data(0).target_speed.empty());
}

// Issue 26: the top of an action range with "off" designs no buffer, and the guard closes a
// site whose bound is negative (here a 20% release margin under a 12% capacity drop).
TEST(TrafficEnv, OffActionGivesTheSmoothedTseAndTheGuardIsInTheInfo) {
  const EnvConfig cfg =
      LoadEnvConfig({"episode.duration_s=3000", "action.off_band_veh_per_m=0.02"});
  TrafficVecEnv env(cfg, 2, 1);
  EXPECT_EQ(env.spec().action_high, cfg.action.rho_b_max_veh_per_m + 0.02);
  env.SetAutoreset(false);
  std::vector<float> obs;
  env.Reset(3, &obs);
  StepResult r;
  int buffered = 0, off = 0;
  for (int k = 0; k < 40; ++k) {
    // The smoothed profile the next Design works on (the Observe of the last step's end).
    const std::vector<double> smoothed = env.plan(1).lanes[0].smoothed_mps;
    env.Step({0.26f, 1.0f}, &r);                      // 1.0 clips to the top: "off"
    EXPECT_EQ(env.applied_target(1), smoothed) << k;  // the smoothed TSE, bit for bit
    EXPECT_TRUE(r.info[0].guard_open);
    EXPECT_TRUE(r.info[1].guard_open);
    EXPECT_EQ(r.info[1].rho_b, 0.0);
    EXPECT_FALSE(env.last_design(1).has_buffer());
    off += env.last_design(1).status == design::DesignStatus::kOff ? 1 : 0;
    buffered += env.last_design(0).has_buffer() ? 1 : 0;
  }
  EXPECT_GT(buffered, 0);
  EXPECT_EQ(off, 40);  // the known site is designed "off" at every step
  const EnvConfig closed = LoadEnvConfig(
      {"episode.duration_s=3000", "action.off_band_veh_per_m=0.02", "buffer.release_margin=0.2"});
  ASSERT_FALSE(design::SiteGainBound(closed.PipelineOptions().guard.site).positive());
  TrafficVecEnv env2(closed, 1, 1);
  env2.SetAutoreset(false);
  env2.Reset(3, &obs);
  for (int k = 0; k < 40; ++k) {
    env2.Step({0.26f}, &r);
    EXPECT_FALSE(r.info[0].guard_open);
    EXPECT_EQ(r.info[0].rho_b, static_cast<double>(0.26f));  // what the agent asked
    EXPECT_EQ(env2.last_design(0).status, design::DesignStatus::kGuardClosed);
    EXPECT_EQ(r.info[0].buffer_length_m, 0.0);
  }
}

TEST(TrafficEnv, VehiclesAreConservedOverAnEpisode) {
  EnvConfig cfg = LoadEnvConfig();
  TrafficVecEnv env(cfg, 2, 2);
  env.SetAutoreset(false);
  std::vector<float> obs;
  env.Reset(21, &obs);
  std::vector<double> mass0;
  for (int i = 0; i < 2; ++i) mass0.push_back(env.road_data(i).Mass(env.road_model(i).dx));
  StepResult r;
  double queue_peak = 0.0;
  for (int k = 0; k < env.spec().max_episode_steps; ++k) {
    env.Step(Actions(env.spec(), 2, k), &r);
    queue_peak = std::max(queue_peak, r.info[0].queue_veh);
  }
  for (int i = 0; i < 2; ++i) {
    const model::RoadData& d = env.road_data(i);
    const double mass = d.Mass(env.road_model(i).dx);
    const double scale = 1.0 + d.cum_inflow_veh;
    EXPECT_NEAR(mass - mass0[i], d.cum_inflow_veh - d.cum_outflow_veh, 1e-9 * scale);
    EXPECT_NEAR(d.cum_demand_veh, d.cum_inflow_veh + d.queue_veh, 1e-9 * scale);
    // The demand that arrived is the episode's demand profile integrated exactly.
    const EpisodeDraw& dr = env.episode_draw(i);
    const double demand =
        dr.demand_level *
        cfg.demand.Integral(-dr.demand_shift_s, cfg.episode.duration_s - dr.demand_shift_s);
    EXPECT_NEAR(d.cum_demand_veh, demand, 1e-9 * scale);
    EXPECT_GE(d.queue_veh, -1e-9);
  }
}

TEST(TrafficEnv, NoPassingAvsAreZeroFluxShocksAndLowerTheOneLaneThroughput) {
  // configs/onelane.toml, which sets av.passing = false (env_config.h AvOptions): every AV of the
  // solver is the alpha = 0 shock, the design keeps the car-following meter, and vehicles
  // are still conserved. The slowest buffer then passes less than through the law's
  // alpha_cf shock, which lets the platoon through at q_cf at once (README, issue 16).
  const std::string onelane = std::string(VSL_SOURCE_DIR) + "/configs/onelane.toml";
  const EnvConfig held = LoadEnvConfig({}, onelane);  // the shipped one-lane config
  const EnvConfig law = LoadEnvConfig({"av.passing=true"}, onelane);
  ASSERT_FALSE(held.av.passing);
  EXPECT_TRUE(held.PipelineOptions().design.law.car_following);
  double served[2] = {0.0, 0.0};
  for (int k = 0; k < 2; ++k) {
    TrafficVecEnv env(k == 0 ? held : law, 1, 1);
    env.SetAutoreset(false);
    std::vector<float> obs;
    env.Reset(7, &obs);
    const double mass0 = env.road_data(0).Mass(env.road_model(0).dx);
    StepResult r;
    int avs_seen = 0;
    for (int s = 0; s < env.spec().max_episode_steps; ++s) {
      env.Step({static_cast<float>(held.action.rho_b_max_veh_per_m)}, &r);
      served[k] += r.info[0].throughput_veh_per_h / 60.0;
      for (const model::AvState& av : env.road_data(0).avs) {
        ++avs_seen;
        EXPECT_EQ(av.law, k == 0 ? model::AvLaw::kAlpha : model::AvLaw::kCarFollowing);
        if (k == 0) {
          EXPECT_EQ(av.alpha, 0.0);
        }
      }
    }
    EXPECT_GT(avs_seen, 0);
    const model::RoadData& d = env.road_data(0);
    const double scale = 1.0 + d.cum_inflow_veh;
    EXPECT_NEAR(d.Mass(env.road_model(0).dx) - mass0, d.cum_inflow_veh - d.cum_outflow_veh,
                1e-9 * scale);
  }
  EXPECT_LT(served[0], 0.95 * served[1]);
  // passing = false with the alpha law (several lanes: traffic passes AVs) is an error.
  try {
    LoadEnvConfig({"av.passing=false"});
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("av.passing"), std::string::npos) << e.what();
  }
}

TEST(TrafficEnv, AvInflowFollowsPenetration) {
  // Control off: AVs drive with the traffic, so their share on the road stays near the
  // penetration rate. Target speeds (the preventive stretch most of all) slow AVs below
  // the vehicles that pass them, which raises their share on the road by design.
  const EnvConfig cfg = LoadEnvConfig({"av.penetration=0.1"});
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  env.SetControlEnabled(false);
  std::vector<float> obs;
  env.Reset(4, &obs);
  const model::RoadData& d0 = env.road_data(0);
  const int64_t initial = static_cast<int64_t>(d0.avs.size());
  EXPECT_EQ(initial, std::llround(env.episode_draw(0).initial_density_veh_per_m *
                                  env.road_model(0).length_m * 0.1));
  StepResult r;
  size_t max_on_road = 0;
  for (int k = 0; k < env.spec().max_episode_steps; ++k) {
    env.Step({0.1f}, &r);
    const model::RoadData& d = env.road_data(0);
    int64_t max_id = -1;
    for (const model::AvState& a : d.avs) {
      EXPECT_TRUE(a.on_road);  // AVs that left are dropped
      EXPECT_GE(a.position_m, 0.0);
      EXPECT_LT(a.position_m, env.road_model(0).length_m);
      max_id = std::max(max_id, a.id);
    }
    max_on_road = std::max(max_on_road, d.avs.size());
    // Inserted so far = floor(phase + penetration * admitted inflow) (to accumulation round-off).
    const double expected = std::floor(env.episode_draw(0).av_phase + 0.1 * d.cum_inflow_veh);
    EXPECT_NEAR(static_cast<double>(max_id + 1 - initial), expected, 1.0);
  }
  // The road never holds more AVs than the penetration share of its vehicles allows (+ slack).
  const model::RoadData& d = env.road_data(0);
  EXPECT_LE(static_cast<double>(d.avs.size()), 0.1 * d.Mass(env.road_model(0).dx) + 3.0);
  EXPECT_GT(max_on_road, 10u);
}

TEST(TrafficEnv, LatencyShiftsObservationByWholeIntervals) {
  // Control off: the dynamics do not depend on the observation, so the delayed run sees
  // exactly the undelayed observations three intervals later (pings off: they are fresh).
  // Memoryless rows (the shipped config stacks 4), so that one row is one observation.
  const EnvConfig fresh =
      LoadEnvConfig({"observation.latency_s=0", "observation.pings=false",
                     "observation.memory_snapshots=1", "observation.memory_actions=0"});
  const EnvConfig late =
      LoadEnvConfig({"observation.latency_s=180", "observation.pings=false",
                     "observation.memory_snapshots=1", "observation.memory_actions=0"});
  TrafficVecEnv a(fresh, 2, 1), b(late, 2, 2);
  a.SetControlEnabled(false);
  b.SetControlEnabled(false);
  std::vector<float> oa, ob;
  a.Reset(9, &oa);
  b.Reset(9, &ob);
  EXPECT_EQ(oa, ob);
  std::vector<std::vector<float>> ha = {oa}, hb = {ob};
  StepResult r;
  for (int k = 0; k < 15; ++k) {
    a.Step({0.1f, 0.1f}, &r);
    ha.push_back(r.obs);
    b.Step({0.1f, 0.1f}, &r);
    hb.push_back(r.obs);
  }
  for (size_t k = 0; k < hb.size(); ++k) EXPECT_EQ(hb[k], ha[k >= 3 ? k - 3 : 0]) << "step " << k;
  EXPECT_NE(ha[10], ha[0]);
  // The measured snapshot is the same in both; only what is observed lags.
  EXPECT_EQ(a.measured_segment_speeds(0), b.measured_segment_speeds(0));
  EXPECT_NE(b.observed_segment_speeds(0), b.measured_segment_speeds(0));
}

TEST(TrafficEnv, NoiseIsSeededPerEnv) {
  const EnvConfig cfg =
      LoadEnvConfig({"observation.noise_std_mps=1.0", "episode.initial_density_min_veh_per_m=0.04",
                     "episode.initial_density_max_veh_per_m=0.04"});
  TrafficVecEnv env(cfg, 2, 1);
  std::vector<float> obs;
  env.Reset(3, &obs);
  // Same initial state, different noise draws.
  EXPECT_EQ(env.road_data(0).rho, env.road_data(1).rho);
  EXPECT_NE(env.measured_segment_speeds(0), env.measured_segment_speeds(1));
}

TEST(TrafficEnv, ObservationIsSmoothedSegmentSpeedAtOffsets) {
  // Without pings the fused profile is the segment profile; x_bn is the known zone head.
  const EnvConfig cfg = LoadEnvConfig({"observation.pings=false"});
  TrafficVecEnv env(cfg, 1, 1);
  std::vector<float> obs;
  env.Reset(2, &obs);
  StepResult r;
  for (int k = 0; k < 40; ++k) env.Step({0.15f}, &r);
  design::SpeedProfile p(env.segment_centres_m(), env.observed_segment_speeds(0));
  for (size_t k = 0; k < cfg.observation.offsets_m.size(); ++k) {
    const double x = env.zone_start_m() + cfg.observation.offsets_m[k];
    EXPECT_FLOAT_EQ(r.obs[k],
                    static_cast<float>(design::SmoothSpeedAt(cfg.pipeline.smoothing, p, x)));
  }
  // Space-mean segment speeds lie within the range of their cells' speeds.
  for (float v : r.obs) {
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, cfg.road.speed_limit_mps + 1e-6);
  }
}

TEST(TrafficEnv, TerminatesOnQueueGuardOnlyWhenEnabled) {
  // Demand three times the peak exceeds the road's capacity: the point queue grows.
  const EnvConfig cfg = LoadEnvConfig(
      {"episode.terminate_on_queue_veh=1e-6", "demand.level_min=3.0", "demand.level_max=3.0"});
  TrafficVecEnv env(cfg, 1, 1);
  std::vector<float> obs;
  env.Reset(1, &obs);
  StepResult r;
  bool terminated = false;
  for (int k = 0; k < env.spec().max_episode_steps && !terminated; ++k) {
    env.Step({0.1f}, &r);
    terminated = r.terminated[0] != 0;
    if (terminated) {
      EXPECT_EQ(r.truncated[0], 0);
      EXPECT_GE(r.info[0].queue_veh, 1e-6);
      EXPECT_EQ(env.episode_step(0), 0);  // autoreset
    }
  }
  EXPECT_TRUE(terminated);
}

}  // namespace
}  // namespace vsl::envs

namespace vsl::envs {
namespace {

// The zone inputs' oracle (observation.zone_source = "oracle", issue 27 item 5): the row's
// q_cap_hat is the episode's own zone capacity (its drawn severity) and rho_zone the zone's
// mean density; with "pings" the same episode's row holds the pipeline's estimate.
TEST(TrafficEnv, ZoneOracleIsTheEpisodesCapacityAndTheZonesDensity) {
  const std::vector<std::string> base = {
      "observation.memory_snapshots=1", "observation.memory_actions=0", "planner.zone_inputs=true"};
  std::vector<std::string> oracle = base;
  oracle.push_back("observation.zone_source=\"oracle\"");
  const EnvConfig cfg = testing::LoadEnvConfig(oracle);
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  const std::size_t n = cfg.observation.offsets_m.size();
  ASSERT_EQ(env.spec().obs_dim, static_cast<int>(n + 2));
  std::vector<float> obs;
  env.Reset(5, &obs);
  StepResult step;
  for (int k = 0; k < 20; ++k) env.Step({0.26f}, &step);
  const model::ZoneSpec& z = cfg.road.zones[cfg.BottleneckZone()];
  const double want =
      model::ComputeDynamicZoneCapacity(cfg.ZoneLawAtSeverity(env.episode_draw(0).severity),
                                        z.speed_limit_mps, cfg.road.rho_max_veh_per_m)
          .metered_capacity_veh_per_s;
  EXPECT_EQ(step.obs[n], static_cast<float>(want));
  const model::RoadModel& m = env.road_model(0);
  const model::RoadModel::DynamicZone& dz = m.dynamic_zones.front();
  double k = 0.0;
  for (int j = dz.first_cell; j < dz.last_cell; ++j) k += env.road_data(0).rho[j];
  EXPECT_EQ(step.obs[n + 1], static_cast<float>(k / (dz.last_cell - dz.first_cell)));
  // The deployed source, on the same episode: the pipeline's values, not the oracle's.
  TrafficVecEnv pings(testing::LoadEnvConfig(base), 1, 1);
  pings.SetAutoreset(false);
  pings.Reset(5, &obs);
  for (int k2 = 0; k2 < 20; ++k2) pings.Step({0.26f}, &step);
  const control::LanePlan& L = pings.plan(0).lanes.front();
  EXPECT_EQ(step.obs[n], static_cast<float>(L.zone_capacity_veh_per_s));
  EXPECT_EQ(step.obs[n + 1], static_cast<float>(L.zone_density_veh_per_m));
  EXPECT_NE(L.zone_capacity_veh_per_s, want);
  // The oracle needs the zone inputs on.
  try {
    testing::LoadEnvConfig({"observation.zone_source=\"oracle\""});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'observation.zone_source'"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace vsl::envs
