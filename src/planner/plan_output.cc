#include "src/planner/plan_output.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "src/io/hdf5_io.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

std::string Fixed1(double v) {
  char buf[64];
  // -0.0 would print as "-0.0"; the plan never has negative values, normalise anyway.
  if (v == 0.0) v = 0.0;
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Lane indices in increasing lane_num order.
std::vector<std::size_t> LaneOrder(const Plan& plan) {
  std::vector<std::size_t> order(plan.lanes.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return plan.lanes[a].lane_num < plan.lanes[b].lane_num;
  });
  return order;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(path + ": cannot open for writing");
  f << text;
  f.close();
  if (!f) throw std::runtime_error(path + ": write failed");
}

double NaN() { return std::numeric_limits<double>::quiet_NaN(); }

}  // namespace

std::string PlanToJson(const Plan& plan) {
  nlohmann::ordered_json arr = nlohmann::ordered_json::array();
  const std::string published = Fixed1(plan.published_at);
  for (std::size_t li : LaneOrder(plan)) {
    const LanePlan& L = plan.lanes[li];
    const std::string lane = std::to_string(L.lane_num);
    // The grid is strictly increasing, so grid order is position order.
    for (std::size_t i = 0; i < plan.grid_x.size(); ++i) {
      nlohmann::ordered_json r;
      r["position"] = Fixed1(plan.grid_x[i]);
      r["lane_num"] = lane;
      r["target_speed"] = Fixed1(L.target_mps[i]);
      r["max_headway"] = std::to_string(L.max_headway[i]);
      r["published_at"] = published;
      arr.push_back(std::move(r));
    }
  }
  return arr.dump(1) + "\n";
}

ProfileFormat ProfileFormatFor(const std::string& path, const std::string& what) {
  const std::string p = Lower(path);
  if (EndsWith(p, ".h5") || EndsWith(p, ".hdf5")) return ProfileFormat::kHdf5;
  if (EndsWith(p, ".csv")) return ProfileFormat::kCsv;
  throw InputError(what + " '" + path + "': unknown extension (expected .h5, .hdf5 or .csv)");
}

std::string PlanProfileCsv(const Plan& plan) {
  std::ostringstream os;
  os.precision(10);
  os << "# vsl plan stage profile: published_at=" << Fixed1(plan.published_at)
     << " tse_time_s=" << Fixed1(plan.tse_time_s) << " pings_used=" << plan.fusion.pings_used
     << " vehicles=" << plan.fusion.vehicles << "\n";
  const std::vector<std::size_t> order = LaneOrder(plan);
  for (std::size_t li : order) {
    const LanePlan& L = plan.lanes[li];
    const auto& d = L.design;
    os << "# lane " << L.lane_num << ": standing_bottleneck_m=";
    if (L.bottleneck.standing_bottleneck_m)
      os << *L.bottleneck.standing_bottleneck_m;
    else
      os << "none";
    os << " policy_queried=" << (L.policy_queried ? 1 : 0);
    // The guard (issue 26), only where it is on: a plan without it reads as before.
    if (plan.guard)
      os << " guard_open=" << (L.guard_open ? 1 : 0)
         << " guard_rate_gain_veh_per_s=" << plan.guard->rate_gain_veh_per_s
         << " guard_platoon_locks=" << (plan.guard->platoon_locks ? 1 : 0);
    if (L.policy_queried) os << " rho_b_veh_per_m=" << L.rho_b_veh_per_m;
    os << " design_status=" << design::DesignStatusName(d.status)
       << " decel_status=" << design::DecelStatusName(d.decel_status)
       << " queue_start_m=" << d.queue_start_m << " buffer_start_m=" << d.buffer_start_m
       << " buffer_length_m=" << d.buffer_length_m << " buffer_speed_mps=" << d.buffer_speed_mps
       << " decel_start_m=" << d.decel_start_m << " decel_length_m=" << d.decel_length_m
       << " fusion_vehicles=" << L.fusion_vehicles << " fusion_cells=" << L.fusion_cells << "\n";
    for (const control::Site& site : L.sites)
      os << "# lane " << L.lane_num << " site: x_m=" << site.x_m
         << " known=" << (site.known ? 1 : 0) << " rho_b_veh_per_m=" << site.rho_b_veh_per_m
         << " design_status=" << design::DesignStatusName(site.design.status)
         << " buffer_length_m=" << site.design.buffer_length_m
         << (plan.guard ? (site.guard_open ? " guard_open=1" : " guard_open=0") : "") << "\n";
    if (L.mpc) {
      const control::MpcReport& m = *L.mpc;
      os << "# lane " << L.lane_num << " mpc: status=" << control::MpcStatusName(m.status)
         << " ipopt_status=" << (m.ipopt_status.empty() ? "none" : m.ipopt_status)
         << " iterations=" << m.iterations << " objective=" << m.objective
         << " solve_ms=" << m.solve_ms << " steps=" << m.steps
         << " horizon_end_m=" << m.horizon_end_m << " horizon_s=" << m.horizon_s
         << " max_delay_m=" << m.max_delay_m << " reused_from_lane=";
      if (L.mpc_reused_from_lane >= 0)
        os << L.mpc_reused_from_lane;
      else
        os << "none";
      os << " message=\"" << m.message << "\"\n";
    }
    for (const auto& f : L.bottleneck.frontiers)
      os << "# lane " << L.lane_num << " frontier: type=" << design::FrontierTypeName(f.type)
         << " position_m=" << f.position_m << " mean_position_m=" << f.mean_position_m
         << " speed_mps=" << f.speed_mps << " age_updates=" << f.age_updates << "\n";
  }
  os << "lane_num,position_m,raw_mps,fused_mps,smoothed_mps,density_veh_per_m,"
        "target_speed_mps,max_headway\n";
  for (std::size_t li : order) {
    const LanePlan& L = plan.lanes[li];
    for (std::size_t i = 0; i < plan.grid_x.size(); ++i)
      os << L.lane_num << ',' << plan.grid_x[i] << ',' << L.raw_mps[i] << ',' << L.fused_mps[i]
         << ',' << L.smoothed_mps[i] << ',' << L.density_veh_per_m[i] << ',' << L.target_mps[i]
         << ',' << L.max_headway[i] << '\n';
  }
  return os.str();
}

void WritePlanProfileHdf5(const Plan& plan, const std::string& path,
                          const std::string& config_toml) {
  io::H5File f = io::H5File::Create(path);
  f.WriteStringAttr("/", "vsl_version", VSL_VERSION);
  f.WriteStringAttr("/", "config", config_toml);
  f.WriteDoubleAttr("/", "published_at", plan.published_at);
  f.WriteDoubleAttr("/", "tse_time_s", plan.tse_time_s);
  f.WriteStringAttr("/", "units",
                    "SI: x m; *_mps m/s; density_veh_per_m veh/m (FD estimate, all lanes' "
                    "rho_max); max_headway ACC gap 0/1/2; times Unix s");
  f.WriteDataset1D("/x", plan.grid_x, "m");
  for (std::size_t li : LaneOrder(plan)) {
    const LanePlan& L = plan.lanes[li];
    const std::string g = "/lane_" + std::to_string(L.lane_num);
    f.CreateGroup(g);
    f.WriteDataset1D(g + "/raw_mps", L.raw_mps, "m/s");
    f.WriteDataset1D(g + "/fused_mps", L.fused_mps, "m/s");
    f.WriteDataset1D(g + "/smoothed_mps", L.smoothed_mps, "m/s");
    f.WriteDataset1D(g + "/density_veh_per_m", L.density_veh_per_m, "veh/m");
    f.WriteDataset1D(g + "/target_speed_mps", L.target_mps, "m/s");
    f.WriteInt64Dataset1D(g + "/max_headway",
                          std::vector<int64_t>(L.max_headway.begin(), L.max_headway.end()), "");
    const auto& d = L.design;
    f.WriteDoubleAttr(g, "lane_num", L.lane_num);
    f.WriteDoubleAttr(
        g, "standing_bottleneck_m",
        L.bottleneck.standing_bottleneck_m ? *L.bottleneck.standing_bottleneck_m : NaN());
    f.WriteDoubleAttr(g, "rho_b_veh_per_m", L.policy_queried ? L.rho_b_veh_per_m : NaN());
    if (plan.guard) {  // issue 26, only where the guard is on
      f.WriteDoubleAttr(g, "guard_open", L.guard_open ? 1.0 : 0.0);
      f.WriteDoubleAttr(g, "guard_rate_gain_veh_per_s", plan.guard->rate_gain_veh_per_s);
      f.WriteDoubleAttr(g, "guard_platoon_locks", plan.guard->platoon_locks ? 1.0 : 0.0);
    }
    f.WriteStringAttr(g, "design_status", design::DesignStatusName(d.status));
    f.WriteStringAttr(g, "decel_status", design::DecelStatusName(d.decel_status));
    f.WriteDoubleAttr(g, "queue_start_m", d.queue_start_m);
    f.WriteDoubleAttr(g, "buffer_start_m", d.buffer_start_m);
    f.WriteDoubleAttr(g, "buffer_length_m", d.buffer_length_m);
    f.WriteDoubleAttr(g, "buffer_speed_mps", d.buffer_speed_mps);
    f.WriteDoubleAttr(g, "decel_start_m", d.decel_start_m);
    f.WriteDoubleAttr(g, "decel_length_m", d.decel_length_m);
    f.WriteStringAttr(g, "planner", control::TargetModeName(plan.mode));
    if (L.mpc) {
      f.WriteStringAttr(g, "mpc_status", control::MpcStatusName(L.mpc->status));
      f.WriteStringAttr(g, "mpc_message", L.mpc->message);
      f.WriteDoubleAttr(g, "mpc_iterations", L.mpc->iterations);
      f.WriteDoubleAttr(g, "mpc_objective", L.mpc->objective);
      f.WriteDoubleAttr(g, "mpc_max_delay_m", L.mpc->max_delay_m);
    }
    {
      std::vector<double> sx, known, rho, len;
      for (const control::Site& site : L.sites) {
        sx.push_back(site.x_m);
        known.push_back(site.known ? 1.0 : 0.0);
        rho.push_back(site.rho_b_veh_per_m);
        len.push_back(site.design.buffer_length_m);
      }
      const std::string sg = g + "/sites";
      f.CreateGroup(sg);
      f.WriteDataset1D(sg + "/x_m", sx, "m");
      f.WriteDataset1D(sg + "/known", known, "");
      f.WriteDataset1D(sg + "/rho_b_veh_per_m", rho, "veh/m");
      f.WriteDataset1D(sg + "/buffer_length_m", len, "m");
    }
    std::vector<double> pos, mean, speed, age, type;
    for (const auto& fr : L.bottleneck.frontiers) {
      pos.push_back(fr.position_m);
      mean.push_back(fr.mean_position_m);
      speed.push_back(fr.speed_mps);
      age.push_back(fr.age_updates);
      type.push_back(static_cast<double>(static_cast<int>(fr.type)));
    }
    const std::string fg = g + "/frontiers";
    f.CreateGroup(fg);
    f.WriteStringAttr(fg, "types", "0 transient, 1 standing, 2 shockwave");
    f.WriteDataset1D(fg + "/position_m", pos, "m");
    f.WriteDataset1D(fg + "/mean_position_m", mean, "m");
    f.WriteDataset1D(fg + "/speed_mps", speed, "m/s");
    f.WriteDataset1D(fg + "/age_updates", age, "");
    f.WriteDataset1D(fg + "/type", type, "");
  }
  f.Close();
}

void WritePlanOutputs(const Plan& plan, const std::string& json_path,
                      const std::string& profile_path, const std::string& config_toml) {
  util::AtomicOutput json(json_path);
  WriteText(json.temp_path(), PlanToJson(plan));
  std::optional<util::AtomicOutput> prof;
  if (!profile_path.empty()) {
    const ProfileFormat fmt = ProfileFormatFor(profile_path, "--out-profile");
    prof.emplace(profile_path);
    if (fmt == ProfileFormat::kCsv) {
      WriteText(prof->temp_path(), PlanProfileCsv(plan));
    } else {
      WritePlanProfileHdf5(plan, prof->temp_path(), config_toml);
    }
    prof->Commit();
  }
  json.Commit();
}

}  // namespace vsl::planner
