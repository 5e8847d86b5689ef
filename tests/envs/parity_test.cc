// Train what you deploy: the env's control step and the deployed planner are one pipeline.
// The same TSE snapshot and pings, fed to the env's control step (TrafficVecEnv on
// configs/default.toml) and to the planner (control::ControlPipeline::Update on
// configs/planner_default.toml, what `vsl plan --controller constant:<rho_b>` runs), give
// bit-identical targets, headways, rho_b and observations. A change to either side alone
// (its options, its config, its call sequence) breaks this.
#include <gtest/gtest.h>

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "envs/traffic_env.h"
#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/observation_memory.h"
#include "src/control/pipeline.h"
#include "src/io/config.h"
#include "tests/envs/test_config.h"

namespace vsl::envs {
namespace {

control::ControlOptions PlannerDefault() {
  io::Config c =
      io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner_default.toml");
  control::ControlOptions o = control::ParseControlOptions(c);
  c.CheckAllKeysUsed();
  return o;
}

// What the deployed planner queries: a policy whose output is the env's action, read as
// TorchPolicy reads an archive's output (control::RhoBOfAction with its rho_b_off_above).
class ActionPolicy : public control::BufferPolicy {
 public:
  ActionPolicy(double action, std::optional<double> off_above, std::vector<double> obs)
      : action_(action), off_above_(off_above), obs_(std::move(obs)) {}
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return action_; }
  double rho_b_max() const override { return action_; }
  std::optional<double> rho_b_off_above() const override { return off_above_; }
  void Query(const float*, std::size_t batch, double* rho_b) override {
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = control::RhoBOfAction(action_, off_above_);
  }
  std::string Describe() const override { return "action"; }

 private:
  double action_;
  std::optional<double> off_above_;
  std::vector<double> obs_;
};

// The env's control step against the planner with options po, for `steps` steps with the
// actions action(k); returns the number of steps that designed a buffer. off_above: the
// planner's policy's "off" threshold (the archive's rho_b_off_above); statuses counts the
// design statuses seen.
template <typename Action>
int ExpectParity(const EnvConfig& cfg, const control::ControlOptions& po, int steps, uint64_t seed,
                 Action action_of, std::optional<double> off_above = std::nullopt,
                 std::map<design::DesignStatus, int>* statuses = nullptr) {
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  control::ControlPipeline planner(po, control::TargetMode::kDesign, cfg.observation.offsets_m);
  std::vector<float> obs;
  env.Reset(seed, &obs);
  StepResult step;
  int buffered = 0, with_pings = 0;
  for (int k = 0; k < steps; ++k) {
    // A float action, as the env receives it (VecEnv actions are float32).
    const double action = static_cast<float>(action_of(k));
    // The deployed planner on the env's last snapshot and pings, at the env's time.
    ActionPolicy policy(action, off_above, cfg.observation.offsets_m);
    const double rho_b = control::RhoBOfAction(action, off_above);
    const control::Plan plan =
        planner.Update(env.last_snapshot(0), env.last_pings(0), env.road_data(0).t, &policy);
    const control::LanePlan& L = plan.lanes[0];
    // The observation the agent saw is the planner's policy input.
    const std::vector<double>& pobs = L.sites.empty() ? std::vector<double>{} : L.obs_mps;
    if (!L.sites.empty()) {
      EXPECT_EQ(pobs.size(), obs.size());
      if (pobs.size() != obs.size()) return -1;
      for (size_t j = 0; j < obs.size(); ++j)
        if (obs[j] != static_cast<float>(pobs[j])) {
          ADD_FAILURE() << "step " << k << " obs " << j;
          return -1;
        }
    }
    with_pings += env.last_pings(0).empty() ? 0 : 1;
    env.Step({static_cast<float>(action)}, &step);
    obs = step.obs;
    EXPECT_EQ(env.applied_target(0), L.target_mps) << "step " << k;
    EXPECT_EQ(env.applied_headway(0), L.max_headway) << "step " << k;
    EXPECT_EQ(env.last_design(0).status, L.design.status) << "step " << k;
    EXPECT_EQ(env.last_design(0).buffer_length_m, L.design.buffer_length_m) << "step " << k;
    EXPECT_EQ(env.last_design(0).buffer_speed_mps, L.design.buffer_speed_mps) << "step " << k;
    if (env.applied_target(0) != L.target_mps) return -1;
    for (const control::Site& s : L.sites) EXPECT_EQ(s.rho_b_veh_per_m, rho_b);
    EXPECT_EQ(step.info[0].rho_b, rho_b);
    EXPECT_EQ(step.info[0].guard_open, L.guard_open) << "step " << k;
    if (statuses != nullptr) ++(*statuses)[L.design.status];
    buffered += L.design.has_buffer() ? 1 : 0;
  }
  // Not vacuous: pings were fused, under latency.
  EXPECT_GT(with_pings, steps - 10);
  return buffered;
}

// ExpectParity compares the planner's snapshot row with the env's observation, so these runs
// are memoryless (the shipped config stacks 4 rows and 4 actions; the memory rows have their
// own parity test below, ObservationMemoryRowsOfTheEnvEqualThePlannersBitForBit).
const char* const kMemoryless[] = {"observation.memory_snapshots=1",
                                   "observation.memory_actions=0"};

TEST(Parity, EnvControlStepEqualsTheDeployedPlannerBitForBit) {
  const EnvConfig cfg =
      testing::LoadEnvConfig({"episode.duration_s=4200", kMemoryless[0], kMemoryless[1]});
  ASSERT_GT(cfg.observation.latency_s, 0.0);
  ASSERT_TRUE(cfg.observation.pings);
  const int buffered =
      ExpectParity(cfg, PlannerDefault(), 70, 7, [](int k) { return 0.15 + 0.01 * (k % 15); });
  EXPECT_GT(buffered, 5);  // not vacuous: buffers were designed
}

// Issue 26: the same with "off" in the action range (some actions in the band) and the guard
// on, open (the default corridor's bound is positive) and closed (a 20% release margin under
// its 12% drop). The deployed planner gets the archive's off threshold and the site's
// calibrated parameters, as `vsl plan` would.
TEST(Parity, OffAndTheGuardKeepTheEnvAndThePlannerBitForBit) {
  for (const bool closed : {false, true}) {
    std::vector<std::string> sets = {"episode.duration_s=4200", "action.off_band_veh_per_m=0.02",
                                     kMemoryless[0], kMemoryless[1]};
    if (closed) sets.push_back("buffer.release_margin=0.2");
    const EnvConfig cfg = testing::LoadEnvConfig(sets);
    ASSERT_TRUE(cfg.action.OffAbove().has_value());
    control::ControlOptions po = PlannerDefault();
    po.design.release_margin = cfg.pipeline.design.release_margin;
    po.guard = cfg.PipelineOptions().guard;
    ASSERT_TRUE(po.guard.enabled);
    std::map<design::DesignStatus, int> statuses;
    // 0.15 .. 0.32: the top two of every 18 steps are in the "off" band (0.30, 0.32].
    const int buffered = ExpectParity(
        cfg, po, 70, 7, [](int k) { return 0.15 + 0.01 * (k % 18); }, cfg.action.OffAbove(),
        &statuses);
    if (closed) {
      EXPECT_EQ(buffered, 0);
      EXPECT_GT(statuses[design::DesignStatus::kGuardClosed], 60);
    } else {
      EXPECT_GT(buffered, 5);
      EXPECT_GT(statuses[design::DesignStatus::kOff], 4);
    }
  }
}

// The one-lane scenario: configs/onelane.toml (what checkpoints/onelane trained on, the
// car-following AV law, gradual switch-on, release before the zone) against the control
// tables of configs/microsim.toml, where that policy is deployed.
TEST(Parity, OneLaneTrainingEnvEqualsTheMicrosimPlannerBitForBit) {
  io::Config ec = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/onelane.toml",
                                       {"episode.duration_s=4200"});
  const EnvConfig cfg = ParseEnvConfig(ec.root());
  ASSERT_EQ(cfg.av.law, model::AvLaw::kCarFollowing);
  io::Config mc = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/microsim.toml");
  const control::ControlOptions po = control::ParseControlOptions(mc);
  ASSERT_TRUE(po.design.law.car_following);
  ASSERT_GT(po.design.switch_on_s, 0.0);
  ASSERT_GT(po.design.release_before_m, 0.0);
  const int buffered = ExpectParity(cfg, po, 70, 7, [&](int k) {
    return cfg.action.rho_b_min_veh_per_m +
           (cfg.action.rho_b_max_veh_per_m - cfg.action.rho_b_min_veh_per_m) * (k % 5 + 0.5) / 5.0;
  });
  EXPECT_GT(buffered, 5);
}

// Issue 27: with observation memory the env's stacked observation is the row the planner's
// MemoryPolicy builds from the same observations and the same designed rho_b, update after
// update, and the targets stay bit for bit.
class StackedAction : public control::BufferPolicy {
 public:
  StackedAction(control::MemoryLayout l, std::vector<double> obs, bool density = false,
                bool zone = false)
      : layout_(l), obs_(std::move(obs)), density_(density), zone_(zone) {}
  bool observes_density() const override { return density_; }
  bool observes_zone() const override { return zone_; }
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return 0.15; }
  double rho_b_max() const override { return 0.3; }
  control::MemoryLayout memory() const override { return layout_; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override {
    rows.assign(obs, obs + batch * input_dim());
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = action;
  }
  std::string Describe() const override { return "stacked action"; }
  double action = 0.2;
  std::vector<float> rows;

 private:
  control::MemoryLayout layout_;
  std::vector<double> obs_;
  bool density_;
  bool zone_;
};

// The env with memory (and the density channel) against the planner; returns the env's
// last observation row.
std::vector<float> ExpectMemoryParity(const std::vector<std::string>& sets,
                                      const control::MemoryLayout& layout, bool density,
                                      bool expect_multi = true, bool zone = false) {
  const EnvConfig cfg = testing::LoadEnvConfig(sets);
  EXPECT_EQ(cfg.observation.memory, layout);
  EXPECT_EQ(cfg.observation.density_channel, density);
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  EXPECT_EQ(cfg.pipeline.zone_inputs.enabled, zone);
  const std::size_t n =
      cfg.observation.offsets_m.size() * (density ? 2 : 1) + (zone ? control::kZoneInputs : 0);
  EXPECT_EQ(env.spec().obs_dim, static_cast<int>(layout.Dim(n)));
  // The deployed planner's config with the env's density-channel keys.
  control::ControlOptions po = PlannerDefault();
  const control::ControlOptions eo = cfg.PipelineOptions();
  po.density_channel = eo.density_channel;
  po.lanes_per_profile = eo.lanes_per_profile;
  po.vehicle_length_m = eo.vehicle_length_m;
  po.max_gap_m = eo.max_gap_m;
  po.count_penetration = eo.count_penetration;
  po.zone_inputs = eo.zone_inputs;  // the env's zone and its law at severity 1
  control::ControlPipeline planner(po, control::TargetMode::kDesign, cfg.observation.offsets_m);
  auto inner = std::make_shared<StackedAction>(layout, cfg.observation.offsets_m, density, zone);
  std::shared_ptr<control::BufferPolicy> policy = control::WithMemory(inner);
  std::vector<float> obs;
  env.Reset(7, &obs);
  StepResult step;
  int compared = 0, buffered = 0, multi = 0;
  for (int k = 0; k < 60; ++k) {  // of the 70 intervals: the episode goes on after
    const double action = static_cast<float>(0.15 + 0.01 * (k % 15));
    inner->action = action;
    const control::Plan plan =
        planner.Update(env.last_snapshot(0), env.last_pings(0), env.road_data(0).t, policy.get());
    const control::LanePlan& L = plan.lanes[0];
    EXPECT_FALSE(L.sites.empty()) << "step " << k;  // the known head: a row every update
    // The primary site's row (the lane's last; the env observes its primary site).
    EXPECT_EQ(inner->rows.size(), obs.size() * L.sites.size());
    const std::vector<float> primary(inner->rows.end() - static_cast<std::ptrdiff_t>(obs.size()),
                                     inner->rows.end());
    EXPECT_EQ(primary, obs) << "step " << k;
    if (primary != obs) return obs;
    ++compared;
    multi += L.sites.size() > 1 ? 1 : 0;
    env.Step({static_cast<float>(action)}, &step);
    obs = step.obs;
    EXPECT_EQ(env.applied_target(0), L.target_mps) << "step " << k;
    if (env.applied_target(0) != L.target_mps) return obs;
    buffered += L.design.has_buffer() ? 1 : 0;
  }
  EXPECT_EQ(compared, 60);
  EXPECT_GT(buffered, 5);
  if (expect_multi) {  // an identified site beside the known one: the ring followed the primary
    EXPECT_GT(multi, 0);
  }
  // Not vacuous: the last row holds different snapshots and the last actions.
  EXPECT_NE(std::vector<float>(obs.begin(), obs.begin() + n),
            std::vector<float>(obs.begin() + n, obs.begin() + 2 * n));
  const std::size_t a0 = static_cast<std::size_t>(layout.snapshots) * n;
  EXPECT_EQ(obs[a0], static_cast<float>(0.15 + 0.01 * (59 % 15)));
  if (layout.actions > 1) {
    EXPECT_EQ(obs[a0 + 1], static_cast<float>(0.15 + 0.01 * (58 % 15)));
  }
  if (density) {
    // The gaps, not the FD, made some of the design densities.
    const control::LanePlan& L = env.plan(0).lanes[0];
    const std::vector<double> fd = eo.design.fd.DensityFromSpeed(L.fused_mps);
    int from_gaps = 0;
    for (std::size_t i = 0; i < fd.size(); ++i) from_gaps += L.density_veh_per_m[i] != fd[i];
    EXPECT_GT(from_gaps, 5);
  }
  // Save / load keeps the memory: the restored env's next observation is the original's.
  const std::string bytes = env.SaveState();
  TrafficVecEnv copy(cfg, 1, 1);
  copy.SetAutoreset(false);
  std::vector<float> o2;
  copy.Reset(99, &o2);
  copy.LoadState(bytes);
  StepResult s1, s2;
  env.Step({0.2f}, &s1);
  copy.Step({0.2f}, &s2);
  EXPECT_EQ(s1.obs, s2.obs);
  return obs;
}

TEST(Parity, ObservationMemoryRowsOfTheEnvEqualThePlannersBitForBit) {
  ExpectMemoryParity(
      {"episode.duration_s=4200", "observation.memory_snapshots=3", "observation.memory_actions=2"},
      {3, 2}, false);
}

// The density channel and memory on: the env's AVs report the gaps of their local density,
// the planner fuses the same pings into the same design densities and the same rows.
TEST(Parity, DensityChannelAndMemoryKeepTheEnvAndThePlannerBitForBit) {
  ExpectMemoryParity(
      {"episode.duration_s=4200", "observation.memory_snapshots=2", "observation.memory_actions=1",
       "observation.density_channel=true", "planner.lanes_per_profile=4.0"},
      {2, 1}, true);
}

// The count channel alone (issue 27 item 1): pings without gaps, the AV counts scaled by
// the penetration rate; the same design densities and rows in the env and the planner.
TEST(Parity, CountChannelKeepsTheEnvAndThePlannerBitForBit) {
  ExpectMemoryParity(
      {"episode.duration_s=4200", "observation.memory_snapshots=2", "observation.memory_actions=1",
       "observation.density_channel=true", "planner.lanes_per_profile=4.0",
       "observation.gaps=false", "planner.count_penetration=0.04"},
      {2, 1}, true, /*expect_multi=*/false);  // this episode identifies no second site
}

// The zone inputs (issue 27 item 5, session 11): the env's AVs report gaps for the zone's
// estimate (the density channel off), the planner adds the same pings to the same sums and
// the rows end with the same q_cap_hat and rho_zone, bit for bit, through save / load too.
TEST(Parity, ZoneInputsKeepTheEnvAndThePlannerBitForBit) {
  const std::vector<float> last =
      ExpectMemoryParity({"episode.duration_s=4200", "observation.memory_snapshots=2",
                          "observation.memory_actions=1", "planner.zone_inputs=true"},
                         {2, 1}, false, /*expect_multi=*/true, /*zone=*/true);
  // Not vacuous: by minute 60 the zone's pings moved the estimate off the calibrated law's
  // capacity, and the zone density is a density.
  const std::size_t n = 13;
  ASSERT_EQ(last.size(), 2 * (n + control::kZoneInputs) + 1);
  const EnvConfig cfg = testing::LoadEnvConfig({"planner.zone_inputs=true"});
  const control::ControlOptions eo = cfg.PipelineOptions();
  const control::ZoneEstimator est(eo.zone_inputs, eo.design.fd.rho_max_veh_per_m);
  EXPECT_NE(last[n], static_cast<float>(est.Capacity(1.0)));
  EXPECT_GT(last[n], 1.0f);
  EXPECT_LT(last[n], 2.0f);
  EXPECT_GT(last[n + 1], 0.0f);
  EXPECT_LT(last[n + 1], 0.32f);
}

TEST(Parity, KnownBottleneckLaysABufferBeforeBreakdown) {
  const EnvConfig cfg = testing::LoadEnvConfig({"episode.duration_s=3000"});
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  std::vector<float> obs;
  env.Reset(3, &obs);
  StepResult step;
  int first_buffer = -1;
  for (int k = 0; k < 50 && first_buffer < 0; ++k) {
    env.Step({0.26f}, &step);
    if (env.last_design(0).has_buffer()) first_buffer = k;
  }
  ASSERT_GE(first_buffer, 0) << "no buffer in 50 minutes";
  // At that step no queue stands anywhere: no frontier in the snapshot the design used,
  // and the zone's speed limit is still above its congested value.
  const control::Plan& p = env.plan(0);
  EXPECT_FALSE(p.lanes[0].bottleneck.standing_bottleneck_m.has_value());
  const model::ZoneSpec& z = cfg.road.zones[cfg.BottleneckZone()];
  const model::RoadModel& m = env.road_model(0);
  const int j = static_cast<int>(0.5 * (z.start_m + z.end_m) / m.dx);
  EXPECT_GT(env.road_data(0).gamma[j], z.law.congested_speed_limit_mps + 1.0);
  // Today's behaviour (identification only) stays selectable, and does not act then.
  const EnvConfig id_only =
      testing::LoadEnvConfig({"episode.duration_s=3000", "bottleneck.known_m=[]"});
  TrafficVecEnv env2(id_only, 1, 1);
  env2.SetAutoreset(false);
  env2.Reset(3, &obs);
  for (int k = 0; k <= first_buffer; ++k) env2.Step({0.26f}, &step);
  EXPECT_FALSE(env2.last_design(0).has_buffer());
  EXPECT_TRUE(env2.plan(0).lanes[0].sites.empty() || !env2.plan(0).lanes[0].sites.back().known);
}

TEST(Parity, IdentificationStillFindsAnUnknownBottleneck) {
  // A known head in the wrong place; without control the zone breaks down, and the
  // standing queue it holds is found as a site of its own.
  const EnvConfig cfg =
      testing::LoadEnvConfig({"episode.duration_s=5400", "bottleneck.known_m=[3000.0]"});
  TrafficVecEnv env(cfg, 1, 1);
  env.SetAutoreset(false);
  env.SetControlEnabled(false);
  std::vector<float> obs;
  env.Reset(11, &obs);
  StepResult step;
  bool found = false;
  for (int k = 0; k < 90 && !found; ++k) {
    env.Step({0.2f}, &step);
    for (const control::Site& s : env.plan(0).lanes[0].sites)
      if (!s.known && s.x_m > 8000.0 && s.x_m < 10000.0) found = true;
  }
  EXPECT_TRUE(found);
}

}  // namespace
}  // namespace vsl::envs
