#include "src/microsim/output.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "src/io/atomic_file.h"
#include "src/io/hdf5_io.h"
#include "src/io/plot.h"

namespace vsl::microsim {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// The paper's table ("Numerical Experiments", "Performance Analysis").
struct PaperRow {
  const char* key;
  const char* label;
  double baseline, planner;
  double RunMetrics::*field;
};
const PaperRow kPaper[] = {
    {"throughput_veh_per_h", "bottleneck throughput (veh/h)", 1492.4, 1567.18,
     &RunMetrics::throughput_veh_per_h},
    {"mpg", "system MPG", 45.16, 52.12, &RunMetrics::mpg},
    {"fuel_gal", "fuel (gal)", 163.57, 137.73, &RunMetrics::fuel_gal},
    {"vmt_mi", "VMT (mi)", 7387.13, 7178.61, &RunMetrics::vmt_mi},
    {"mean_speed_mph", "mean speed (mph)", 40.92, 40.2, &RunMetrics::mean_speed_mph},
    {"speed_std_mph", "speed std (mph)", 20.81, 13.66, &RunMetrics::speed_std_mph},
    // The zone probes (metrics.h); the paper reports the bottleneck throughput only.
    {"throughput_up_veh_per_h", "throughput zone start (veh/h)", kNan, kNan,
     &RunMetrics::throughput_up_veh_per_h},
    {"throughput_mid_veh_per_h", "throughput zone middle (veh/h)", kNan, kNan,
     &RunMetrics::throughput_mid_veh_per_h},
    {"throughput_congested_veh_per_h", "throughput, congested window", kNan, kNan,
     &RunMetrics::throughput_congested_veh_per_h},
    {"zone_congested_share", "zone at congested limit (share)", kNan, kNan,
     &RunMetrics::zone_congested_share},
};

const char* kMetricColumns[] = {"throughput_veh_per_h",
                                "mpg",
                                "fuel_gal",
                                "vmt_mi",
                                "mean_speed_mph",
                                "speed_std_mph",
                                "crossings",
                                "vehicle_steps",
                                "vht_h",
                                "duration_s",
                                "departed",
                                "arrived",
                                "pending_end",
                                "pending_max",
                                "avs",
                                "control_calls",
                                "wall_s",
                                "seed",
                                "throughput_up_veh_per_h",
                                "throughput_mid_veh_per_h",
                                "throughput_congested_veh_per_h",
                                "crossings_up",
                                "crossings_mid",
                                "crossings_congested",
                                "congested_start_s",
                                "congested_end_s",
                                "collisions",
                                "emergency_stops",
                                "emergency_braking_av",
                                "emergency_braking_human",
                                "emergency_braking_severe",
                                "max_decel_av_mps2",
                                "max_decel_human_mps2",
                                "on_ramp_departed",
                                "off_ramp_arrived",
                                "sumo_departed",
                                "sumo_arrived",
                                "running_end",
                                "collisions_av_collider",
                                "collisions_av_victim",
                                "failsafe_steps",
                                "lane_change_steps",
                                "halted_end",
                                "zone_congested_share",
                                "zone_window_steps",
                                "zone_congested_steps"};

std::vector<double> MetricRow(const RunMetrics& m, const RunCounts& c, double wall_s,
                              int64_t seed) {
  return {m.throughput_veh_per_h,
          m.mpg,
          m.fuel_gal,
          m.vmt_mi,
          m.mean_speed_mph,
          m.speed_std_mph,
          static_cast<double>(m.crossings),
          static_cast<double>(m.vehicle_steps),
          m.vht_h,
          m.duration_s,
          static_cast<double>(c.departed),
          static_cast<double>(c.arrived),
          static_cast<double>(c.pending_end),
          static_cast<double>(c.pending_max),
          static_cast<double>(c.avs),
          static_cast<double>(c.control_calls),
          wall_s,
          static_cast<double>(seed),
          m.throughput_up_veh_per_h,
          m.throughput_mid_veh_per_h,
          m.throughput_congested_veh_per_h,
          static_cast<double>(m.crossings_up),
          static_cast<double>(m.crossings_mid),
          static_cast<double>(m.crossings_congested),
          m.congested_start_s,
          m.congested_end_s,
          static_cast<double>(c.collisions),
          static_cast<double>(c.emergency_stops),
          static_cast<double>(c.emergency_braking_av),
          static_cast<double>(c.emergency_braking_human),
          static_cast<double>(c.emergency_braking_severe),
          c.max_decel_av_mps2,
          c.max_decel_human_mps2,
          static_cast<double>(c.on_ramp_departed),
          static_cast<double>(c.off_ramp_arrived),
          static_cast<double>(c.sumo_departed),
          static_cast<double>(c.sumo_arrived),
          static_cast<double>(c.running_end),
          static_cast<double>(c.collisions_av_collider),
          static_cast<double>(c.collisions_av_victim),
          static_cast<double>(c.failsafe_steps),
          static_cast<double>(c.lane_change_steps),
          static_cast<double>(c.halted_end),
          m.zone_congested_share,
          static_cast<double>(m.zone_window_steps),
          static_cast<double>(m.zone_congested_steps)};
}

double Mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}
double Std(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = Mean(v);
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

std::string Fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}
std::string Pad(const std::string& s, std::size_t w) {
  return s.size() >= w ? s + " " : s + std::string(w - s.size(), ' ');
}

}  // namespace

RunRecord MakeRunRecord(const Microsim& sim, const std::string& controller, int64_t seed,
                        double wall_s, TargetLog targets) {
  RunRecord r;
  r.controller = controller;
  r.seed = seed;
  r.metrics = sim.Metrics();
  r.counts = sim.counts();
  r.wall_s = wall_s;
  r.length_m = sim.options().length_m;
  r.duration_s = sim.options().duration_s;
  r.speed_limit_mps = sim.options().speed_limit_mps;
  r.edie = sim.edie();
  r.speed_map = sim.speed_map();
  r.zone = sim.zone_series();
  r.avs = sim.av_tracks();
  r.av_frame = sim.av_frame_cells();
  r.lane_series = sim.lane_series();
  r.standstill = sim.Standstill(3);
  r.lanes = sim.options().lanes;
  r.targets = std::move(targets);
  return r;
}

void WriteRunH5(const std::string& path, const RunRecord& r, const std::string& config_toml) {
  io::AtomicOutput out(path);
  io::H5File f = io::H5File::Create(out.temp_path());
  io::WriteRootAttributes(f, config_toml);
  f.WriteStringAttr("/", "controller", r.controller);
  f.WriteDoubleAttr("/", "seed", static_cast<double>(r.seed));
  f.WriteDoubleAttr("/", "lanes", static_cast<double>(r.lanes));
  const std::size_t ex = r.edie.cells_x(), et = r.edie.cells_t();
  f.WriteDataset1D("/edie/x_m", r.edie.XCentres(), "m");
  f.WriteDataset1D("/edie/t_s", r.edie.TCentres(), "s");
  f.WriteDataset2D("/edie/density_veh_per_m", r.edie.Density(), et, ex, "veh/m");
  f.WriteDataset2D("/edie/flow_veh_per_s", r.edie.Flow(), et, ex, "veh/s");
  f.WriteDataset2D("/edie/speed_mps", r.edie.Speed(), et, ex, "m/s");
  f.WriteDataset2D("/edie/av_share", r.edie.AvShare(), et, ex, "1");
  const std::size_t mx = r.speed_map.cells_x(), mt = r.speed_map.cells_t();
  f.WriteDataset1D("/speed_map/x_m", r.speed_map.XCentres(), "m");
  f.WriteDataset1D("/speed_map/t_s", r.speed_map.TCentres(), "s");
  f.WriteDataset2D("/speed_map/speed_mps", r.speed_map.Speed(), mt, mx, "m/s");
  f.WriteDataset1D("/zone/t_s", r.zone.t_s, "s");
  f.WriteDataset1D("/zone/vehicles", r.zone.vehicles, "veh");
  f.WriteDataset1D("/zone/speed_limit_mps", r.zone.speed_limit_mps, "m/s");
  f.WriteDataset1D("/av/t_s", r.avs.t_s, "s");
  f.WriteDataset2D("/av/position_m", r.avs.position_m, r.avs.t_s.size(), r.avs.avs, "m");
  f.WriteDataset2D("/av/speed_mps", r.avs.speed_mps, r.avs.t_s.size(), r.avs.avs, "m/s");
  const TargetLog& g = r.targets;
  f.WriteDataset1D("/targets/t_s", g.t_s, "s");
  f.WriteDataset1D("/targets/grid_m", g.grid_m, "m");
  f.WriteDataset2D("/targets/target_mps", g.target_mps, g.updates(), g.grid_m.size(), "m/s");
  f.WriteDataset2D("/targets/max_headway", g.max_headway, g.updates(), g.grid_m.size(), "1");
  f.WriteDataset1D("/targets/rho_b_veh_per_m", g.rho_b_veh_per_m, "veh/m");
  f.WriteDataset1D("/targets/bottleneck_m", g.bottleneck_m, "m");
  f.WriteDataset1D("/targets/buffer_start_m", g.buffer_start_m, "m");
  f.WriteDataset1D("/targets/buffer_speed_mps", g.buffer_speed_mps, "m/s");
  io::H5Table t;
  for (const char* c : kMetricColumns) t.columns.push_back(c);
  t.rows.push_back(MetricRow(r.metrics, r.counts, r.wall_s, r.seed));
  f.WriteTable("/metrics", t);
  io::H5Table fr;
  fr.columns = {"av",
                "t_s",
                "xi_m",
                "av_x_m",
                "av_speed_mps",
                "av_time_s",
                "density_veh_per_m",
                "flow_veh_per_s",
                "relative_flow_veh_per_s",
                "target_mps"};
  for (const AvFrameCell& c : r.av_frame)
    fr.rows.push_back({static_cast<double>(c.av), c.t_s, c.xi_m, c.av_x_m, c.av_speed_mps,
                       c.av_time_s, c.density_veh_per_m, c.flow_veh_per_s,
                       c.relative_flow_veh_per_s, c.target_mps});
  f.WriteTable("/av_frame", fr);
  const LaneSeries& ls = r.lane_series;
  f.WriteDataset1D("/lanes/t_s", ls.t_s, "s");
  f.WriteDataset2D("/lanes/vehicles", ls.vehicles, ls.t_s.size(), ls.lane_ids.size(), "veh");
  f.WriteDataset2D("/lanes/halting", ls.halting, ls.t_s.size(), ls.lane_ids.size(), "veh");
  std::string ids;
  for (const std::string& id : ls.lane_ids) ids += (ids.empty() ? "" : " ") + id;
  f.WriteStringAttr("/lanes", "lane_ids", ids);
  io::H5Table st;
  st.columns = {"t_s",      "lane",    "rank",        "lane_position_m", "to_lane_end_m",
                "route",    "is_av",   "driven",      "waiting_s",       "best_lane_offset",
                "lc_right", "lc_left", "leader_gap_m"};
  for (const StandstillVehicle& v : r.standstill)
    st.rows.push_back({v.t_s, static_cast<double>(v.lane), static_cast<double>(v.rank),
                       v.lane_position_m, v.to_lane_end_m, static_cast<double>(v.route),
                       v.is_av ? 1.0 : 0.0, v.driven ? 1.0 : 0.0, v.waiting_s,
                       static_cast<double>(v.best_lane_offset), static_cast<double>(v.lc_right),
                       static_cast<double>(v.lc_left), v.leader_gap_m});
  f.WriteTable("/standstill", st);
  f.Close();
  out.Commit();
}

RunMetrics ReadRunMetrics(const std::string& path, double* wall_s, RunCounts* counts) {
  const io::H5File f = io::H5File::Open(path);
  const io::H5Table t = f.ReadTable("/metrics");
  if (t.rows.size() != 1) throw std::runtime_error(path + ": /metrics must have one row");
  auto col = [&](const std::string& name) {
    for (std::size_t i = 0; i < t.columns.size(); ++i)
      if (t.columns[i] == name) return t.rows[0][i];
    throw std::runtime_error(path + ": /metrics has no column " + name);
  };
  RunMetrics m;
  m.throughput_veh_per_h = col("throughput_veh_per_h");
  m.mpg = col("mpg");
  m.fuel_gal = col("fuel_gal");
  m.vmt_mi = col("vmt_mi");
  m.mean_speed_mph = col("mean_speed_mph");
  m.speed_std_mph = col("speed_std_mph");
  m.crossings = static_cast<int64_t>(col("crossings"));
  m.vehicle_steps = static_cast<int64_t>(col("vehicle_steps"));
  m.vht_h = col("vht_h");
  m.duration_s = col("duration_s");
  m.throughput_up_veh_per_h = col("throughput_up_veh_per_h");
  m.throughput_mid_veh_per_h = col("throughput_mid_veh_per_h");
  m.throughput_congested_veh_per_h = col("throughput_congested_veh_per_h");
  m.crossings_up = static_cast<int64_t>(col("crossings_up"));
  m.crossings_mid = static_cast<int64_t>(col("crossings_mid"));
  m.crossings_congested = static_cast<int64_t>(col("crossings_congested"));
  m.congested_start_s = col("congested_start_s");
  m.congested_end_s = col("congested_end_s");
  m.zone_congested_share = col("zone_congested_share");
  m.zone_window_steps = static_cast<int64_t>(col("zone_window_steps"));
  m.zone_congested_steps = static_cast<int64_t>(col("zone_congested_steps"));
  if (wall_s) *wall_s = col("wall_s");
  if (counts) {
    counts->departed = static_cast<int64_t>(col("departed"));
    counts->arrived = static_cast<int64_t>(col("arrived"));
    counts->pending_end = static_cast<int64_t>(col("pending_end"));
    counts->pending_max = static_cast<int64_t>(col("pending_max"));
    counts->avs = static_cast<int64_t>(col("avs"));
    counts->control_calls = static_cast<int64_t>(col("control_calls"));
    counts->collisions = static_cast<int64_t>(col("collisions"));
    counts->emergency_stops = static_cast<int64_t>(col("emergency_stops"));
    counts->emergency_braking_av = static_cast<int64_t>(col("emergency_braking_av"));
    counts->emergency_braking_human = static_cast<int64_t>(col("emergency_braking_human"));
    counts->emergency_braking_severe = static_cast<int64_t>(col("emergency_braking_severe"));
    counts->max_decel_av_mps2 = col("max_decel_av_mps2");
    counts->max_decel_human_mps2 = col("max_decel_human_mps2");
    counts->on_ramp_departed = static_cast<int64_t>(col("on_ramp_departed"));
    counts->off_ramp_arrived = static_cast<int64_t>(col("off_ramp_arrived"));
    counts->sumo_departed = static_cast<int64_t>(col("sumo_departed"));
    counts->sumo_arrived = static_cast<int64_t>(col("sumo_arrived"));
    counts->running_end = static_cast<int64_t>(col("running_end"));
    counts->collisions_av_collider = static_cast<int64_t>(col("collisions_av_collider"));
    counts->collisions_av_victim = static_cast<int64_t>(col("collisions_av_victim"));
    counts->failsafe_steps = static_cast<int64_t>(col("failsafe_steps"));
    counts->lane_change_steps = static_cast<int64_t>(col("lane_change_steps"));
    counts->halted_end = static_cast<int64_t>(col("halted_end"));
  }
  return m;
}

void WriteRunFigures(const std::string& prefix, const RunRecord& r) {
  // Time-space speed diagram: the speed map with empty cells shown as free flow (an
  // empty road is not a jam), AV trajectories in black.
  std::vector<double> v = r.speed_map.Speed();
  for (double& s : v)
    if (!std::isfinite(s)) s = r.speed_limit_mps;
  io::HeatmapOptions h;
  char title[256];
  const RunMetrics& m = r.metrics;
  std::snprintf(title, sizeof title,
                "%s, seed %lld: %.0f veh/h, %.2f mpg, std %.2f mph (AVs in black)",
                r.controller.c_str(), static_cast<long long>(r.seed), m.throughput_veh_per_h, m.mpg,
                m.speed_std_mph);
  h.title = title;
  h.value_max = std::max(1.0, r.speed_limit_mps);
  h.width_px = 1200;
  h.height_px = 600;
  std::vector<std::vector<double>> ox(r.avs.avs), oy(r.avs.avs);
  for (std::size_t a = 0; a < r.avs.avs; ++a) {
    for (std::size_t k = 0; k < r.avs.t_s.size(); ++k) {
      ox[a].push_back(r.avs.t_s[k] / 60.0);
      oy[a].push_back(r.avs.position_m[k * r.avs.avs + a]);
    }
  }
  io::WriteHeatmapPng(prefix + ".speed.png", h, v, static_cast<int>(r.speed_map.cells_t()),
                      static_cast<int>(r.speed_map.cells_x()), 0.0, r.duration_s / 60.0, 0.0,
                      r.length_m, ox, oy);
  // Density-throughput scatter over the Edie cells (veh/km, veh/h), coloured by AV share.
  const std::vector<double> k = r.edie.Density(), q = r.edie.Flow(), s = r.edie.AvShare();
  std::vector<double> xs, ys, cs;
  for (std::size_t i = 0; i < k.size(); ++i) {
    if (!(k[i] > 0.0)) continue;
    xs.push_back(k[i] * 1000.0);
    ys.push_back(q[i] * 3600.0);
    cs.push_back(s[i]);
  }
  io::ScatterOptions so;
  so.title = r.controller + ": Edie cells 100 m x 60 s, coloured by AV share";
  so.x_label = "density (veh/km)";
  so.y_label = "flow (veh/h)";
  so.colour_label = "AV share";
  so.colour_max = 0.2;
  io::WriteScatterPng(prefix + ".edie.png", so, xs, ys, cs);
}

std::string FormatComparisonTable(const std::vector<ControllerRuns>& rows) {
  const ControllerRuns* base = nullptr;
  for (const auto& r : rows)
    if (r.controller == "none" && !r.runs.empty()) {
      base = &r;
      break;
    }
  std::string out;
  std::string head = Pad("metric", 31) + Pad("paper IDM", 11) + Pad("paper SP", 18);
  for (const auto& r : rows)
    head += Pad(r.controller + " (" + std::to_string(r.runs.size()) + " seeds)", 29);
  out += head + "\n";
  for (const PaperRow& p : kPaper) {
    const bool paper = std::isfinite(p.baseline);
    std::string line = Pad(p.label, 31) + Pad(paper ? Fmt("%.2f", p.baseline) : "-", 11) +
                       Pad(paper ? Fmt("%.2f", p.planner) + " (" +
                                       Fmt("%+.2f%%", 100.0 * (p.planner / p.baseline - 1.0)) + ")"
                                 : "-",
                           18);
    double base_mean = 0.0;
    if (base) {
      std::vector<double> b;
      for (const auto& m : base->runs) b.push_back(m.*(p.field));
      base_mean = Mean(b);
    }
    for (const auto& r : rows) {
      std::vector<double> v;
      for (const auto& m : r.runs) v.push_back(m.*(p.field));
      const double mean = Mean(v);
      std::string cell = Fmt("%.2f", mean);
      if (v.size() > 1) cell += Fmt(" +-%.2f", Std(v));
      if (base && &r != base && base_mean != 0.0)
        cell += " (" + Fmt("%+.2f%%", 100.0 * (mean / base_mean - 1.0)) + ")";
      line += Pad(cell, 29);
    }
    out += line + "\n";
  }
  return out;
}

void WriteSummaryH5(const std::string& path, const std::vector<ControllerRuns>& rows,
                    const std::vector<std::string>& files, const std::string& config_toml) {
  io::AtomicOutput out(path);
  io::H5File f = io::H5File::Create(out.temp_path());
  io::WriteRootAttributes(f, config_toml);
  std::string names, file_list;
  io::H5Table t;
  t.columns = {"controller_index", "seed"};
  for (const PaperRow& p : kPaper) t.columns.push_back(p.key);
  for (std::size_t c = 0; c < rows.size(); ++c) {
    names += (c ? "," : "") + rows[c].controller;
    for (std::size_t i = 0; i < rows[c].runs.size(); ++i) {
      std::vector<double> row = {static_cast<double>(c), static_cast<double>(rows[c].seeds[i])};
      for (const PaperRow& p : kPaper) row.push_back(rows[c].runs[i].*(p.field));
      t.rows.push_back(row);
    }
  }
  for (std::size_t i = 0; i < files.size(); ++i) file_list += (i ? "," : "") + files[i];
  f.WriteTable("/runs", t);
  f.WriteStringAttr("/", "controllers", names);
  f.WriteStringAttr("/", "files", file_list);
  f.Close();
  out.Commit();
}

}  // namespace vsl::microsim
