#include "src/closed_loop/microsim_loop.h"

#include <chrono>
#include <limits>
#include <vector>

#include "src/control/observation_memory.h"
#include "src/control/pipeline.h"
#include "src/microsim/microsim.h"
#include "src/util/input_error.h"

namespace vsl::closed_loop {

void LoopSetup::Validate(const std::string& config) const {
  if (plan.lane_nums.size() != 1)
    throw InputError(config + ": key 'planner.lanes': the microsim corridor has one lane, got " +
                     std::to_string(plan.lane_nums.size()));
  if (plan.start_m < 0.0 || plan.end_m > sim.length_m)
    throw InputError(config + ": key 'planner.end_m': the planner corridor [" +
                     FormatValue(plan.start_m) + ", " + FormatValue(plan.end_m) +
                     "] must lie inside the simulated corridor [0, corridor.length_m = " +
                     FormatValue(sim.length_m) + "]");
  if (plan.max_snapshot_age_s > 0.0 && sim.observation.latency_s > plan.max_snapshot_age_s)
    throw InputError(
        config + ": key 'observation.latency_s': " + FormatValue(sim.observation.latency_s) +
        " s exceeds planner.max_snapshot_age_s = " + FormatValue(plan.max_snapshot_age_s) +
        " s: every snapshot would be stale");
}

std::shared_ptr<control::BufferPolicy> PolicyFor(const LoopSetup& s,
                                                 const control::ControllerSpec& c,
                                                 std::shared_ptr<control::BufferPolicy> learned) {
  std::shared_ptr<control::BufferPolicy> p;
  if (c.kind == control::ControllerKind::kPolicy) {
    if (!learned) throw InputError("controller policy: no policy given (--policy)");
    // A policy with observation memory gets a fresh memory for each run (issue 27).
    p = control::WithMemory(std::move(learned));
  } else if (c.kind == control::ControllerKind::kConstant) {
    p = std::make_shared<control::ConstantPolicy>(c.rho_b);
  } else {
    return nullptr;
  }
  auto scaled = std::make_shared<control::ScaledPolicy>(p, s.lane_scale);
  control::CheckPolicyCompatible(*scaled, s.plan, scaled->Describe());
  return scaled;
}

void AppendPings(const std::vector<microsim::AvPing>& in, int lane,
                 control::VehicleKeyRegistry* keys, std::vector<control::Ping>* out) {
  for (const microsim::AvPing& p : in) {
    control::Ping q{{}, p.time_s, p.position_m, lane, p.speed_mps, p.gap_m};
    if (const auto* clash = keys->Add(p.vehicle_id, 0, &q.vehicle_id))
      throw InputError("microsim AV ids '" + clash->id + "' and '" + p.vehicle_id +
                       "' have the same 64-bit key (FNV-1a, control::VehicleKey): rename one "
                       "in the route file");
    out->push_back(q);
  }
}

microsim::RunRecord RunClosedLoop(const LoopSetup& s, const control::ControllerSpec& c,
                                  std::shared_ptr<control::BufferPolicy> policy, int64_t seed,
                                  const std::string& work_dir) {
  const auto t0 = std::chrono::steady_clock::now();
  microsim::Microsim sim(s.sim, seed, work_dir);
  std::unique_ptr<control::ControlPipeline> pipe;
  if (c.plans())
    pipe = std::make_unique<control::ControlPipeline>(
        s.plan, c.target_mode(), policy ? policy->obs_positions_m() : std::vector<double>{});
  microsim::TargetLog log;
  if (pipe) log.grid_m = pipe->grid();
  const double interval = s.sim.observation.interval_s, latency = s.sim.observation.latency_s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double next = interval;
  control::Plan plan;
  control::TseSnapshot snap;
  std::vector<control::Ping> pings;
  control::VehicleKeyRegistry av_keys;
  while (!sim.done()) {
    sim.Step();
    if (!pipe || sim.time_s() < next - 1e-9) continue;
    const double now = next;
    next += interval;
    const double t_data = now - latency;
    if (t_data < interval - 1e-9) continue;  // the first snapshot is not published yet
    snap.time_s = t_data;
    snap.source = "microsim snapshot t=" + FormatValue(t_data) + " s";
    sim.SegmentSpeeds(t_data, &snap.position_m, &snap.speed_mps);
    pings.clear();
    AppendPings(sim.Pings(now - s.plan.fusion_window_s, now), s.plan.lane_nums[0], &av_keys,
                &pings);
    pipe->Update(snap, pings, now, policy.get(), &plan);
    const control::LanePlan& L = plan.lanes[0];
    microsim::TargetProfile tp;
    tp.x_m = plan.grid_x;
    tp.speed_mps = L.target_mps;
    tp.max_headway = L.max_headway;
    sim.SetTargets(tp);
    log.t_s.push_back(now);
    log.target_mps.insert(log.target_mps.end(), L.target_mps.begin(), L.target_mps.end());
    for (int g : L.max_headway) log.max_headway.push_back(g);
    log.rho_b_veh_per_m.push_back(L.policy_queried ? L.rho_b_veh_per_m : nan);
    log.bottleneck_m.push_back(L.sites.empty() ? nan : L.sites.back().x_m);
    const bool buf = L.design.has_buffer();
    log.buffer_start_m.push_back(buf ? L.design.buffer_start_m : nan);
    log.buffer_speed_mps.push_back(buf ? L.design.buffer_speed_mps : nan);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return microsim::MakeRunRecord(sim, c.name, seed, wall, std::move(log));
}

}  // namespace vsl::closed_loop
