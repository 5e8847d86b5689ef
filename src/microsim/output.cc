#include "src/microsim/output.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <memory>
#include <stdexcept>

#include "src/io/config.h"
#include "src/io/hdf5_io.h"
#include "src/io/plot.h"
#include "src/microsim/scenario.h"
#include "src/microsim/target_figure.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

// The /av_frame table's columns, in order: one list for the writer and the reader.
const char* const kAvFrameColumns[] = {"av",
                                       "t_s",
                                       "xi_m",
                                       "av_x_m",
                                       "av_speed_mps",
                                       "av_time_s",
                                       "density_veh_per_m",
                                       "flow_veh_per_s",
                                       "relative_flow_veh_per_s",
                                       "target_mps"};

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
    // The crossing-interval throughputs (metrics.h, the authors' definition).
    {"throughput_interval_veh_per_h", "zone end, crossing interval", kNan, kNan,
     &RunMetrics::throughput_interval_veh_per_h},
    {"throughput_up_interval_veh_per_h", "zone start, crossing interval", kNan, kNan,
     &RunMetrics::throughput_up_interval_veh_per_h},
    {"throughput_mid_interval_veh_per_h", "zone middle, crossing interval", kNan, kNan,
     &RunMetrics::throughput_mid_interval_veh_per_h},
    // Demand kept out counts (metrics.h): the insertion backlog's wait and the total time.
    {"insertion_wait_veh_h", "insertion wait (veh h)", kNan, kNan,
     &RunMetrics::insertion_wait_veh_h},
    {"total_time_veh_h", "total time incl. wait (veh h)", kNan, kNan,
     &RunMetrics::total_time_veh_h},
};

// The /metrics table of a run record: one row, one column per entry, in this order (new
// columns go at the end). One list for the writer (MetricRow) and the reader
// (ReadRunMetrics), so the two cannot drift apart.
struct MetricColumn {
  enum Kind { kMetrics, kMetricsCount, kCounts, kCountsCount, kWall, kSeed, kEnergyModel };
  const char* name;
  Kind kind;
  double RunMetrics::*metric;
  int64_t RunMetrics::*metric_count;
  double RunCounts::*count_value;
  int64_t RunCounts::*count;
};

const MetricColumn kMetricColumns[] = {
    {"throughput_veh_per_h", MetricColumn::kMetrics, &RunMetrics::throughput_veh_per_h, nullptr,
     nullptr, nullptr},
    {"mpg", MetricColumn::kMetrics, &RunMetrics::mpg, nullptr, nullptr, nullptr},
    {"fuel_gal", MetricColumn::kMetrics, &RunMetrics::fuel_gal, nullptr, nullptr, nullptr},
    {"vmt_mi", MetricColumn::kMetrics, &RunMetrics::vmt_mi, nullptr, nullptr, nullptr},
    {"mean_speed_mph", MetricColumn::kMetrics, &RunMetrics::mean_speed_mph, nullptr, nullptr,
     nullptr},
    {"speed_std_mph", MetricColumn::kMetrics, &RunMetrics::speed_std_mph, nullptr, nullptr,
     nullptr},
    {"crossings", MetricColumn::kMetricsCount, nullptr, &RunMetrics::crossings, nullptr, nullptr},
    {"vehicle_steps", MetricColumn::kMetricsCount, nullptr, &RunMetrics::vehicle_steps, nullptr,
     nullptr},
    {"vht_h", MetricColumn::kMetrics, &RunMetrics::vht_h, nullptr, nullptr, nullptr},
    {"duration_s", MetricColumn::kMetrics, &RunMetrics::duration_s, nullptr, nullptr, nullptr},
    {"departed", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::departed},
    {"arrived", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::arrived},
    {"pending_end", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::pending_end},
    {"pending_max", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::pending_max},
    {"avs", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::avs},
    {"control_calls", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::control_calls},
    {"wall_s", MetricColumn::kWall, nullptr, nullptr, nullptr, nullptr},
    {"seed", MetricColumn::kSeed, nullptr, nullptr, nullptr, nullptr},
    {"throughput_up_veh_per_h", MetricColumn::kMetrics, &RunMetrics::throughput_up_veh_per_h,
     nullptr, nullptr, nullptr},
    {"throughput_mid_veh_per_h", MetricColumn::kMetrics, &RunMetrics::throughput_mid_veh_per_h,
     nullptr, nullptr, nullptr},
    {"throughput_congested_veh_per_h", MetricColumn::kMetrics,
     &RunMetrics::throughput_congested_veh_per_h, nullptr, nullptr, nullptr},
    {"crossings_up", MetricColumn::kMetricsCount, nullptr, &RunMetrics::crossings_up, nullptr,
     nullptr},
    {"crossings_mid", MetricColumn::kMetricsCount, nullptr, &RunMetrics::crossings_mid, nullptr,
     nullptr},
    {"crossings_congested", MetricColumn::kMetricsCount, nullptr, &RunMetrics::crossings_congested,
     nullptr, nullptr},
    {"congested_start_s", MetricColumn::kMetrics, &RunMetrics::congested_start_s, nullptr, nullptr,
     nullptr},
    {"congested_end_s", MetricColumn::kMetrics, &RunMetrics::congested_end_s, nullptr, nullptr,
     nullptr},
    {"collisions", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::collisions},
    {"emergency_stops", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::emergency_stops},
    {"emergency_braking_av", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::emergency_braking_av},
    {"emergency_braking_human", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::emergency_braking_human},
    {"emergency_braking_severe", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::emergency_braking_severe},
    {"max_decel_av_mps2", MetricColumn::kCounts, nullptr, nullptr, &RunCounts::max_decel_av_mps2,
     nullptr},
    {"max_decel_human_mps2", MetricColumn::kCounts, nullptr, nullptr,
     &RunCounts::max_decel_human_mps2, nullptr},
    {"on_ramp_departed", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::on_ramp_departed},
    {"off_ramp_arrived", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::off_ramp_arrived},
    {"sumo_departed", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::sumo_departed},
    {"sumo_arrived", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::sumo_arrived},
    {"running_end", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::running_end},
    {"collisions_av_collider", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::collisions_av_collider},
    {"collisions_av_victim", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::collisions_av_victim},
    {"failsafe_steps", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::failsafe_steps},
    {"lane_change_steps", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::lane_change_steps},
    {"halted_end", MetricColumn::kCountsCount, nullptr, nullptr, nullptr, &RunCounts::halted_end},
    {"zone_congested_share", MetricColumn::kMetrics, &RunMetrics::zone_congested_share, nullptr,
     nullptr, nullptr},
    {"zone_window_steps", MetricColumn::kMetricsCount, nullptr, &RunMetrics::zone_window_steps,
     nullptr, nullptr},
    {"zone_congested_steps", MetricColumn::kMetricsCount, nullptr,
     &RunMetrics::zone_congested_steps, nullptr, nullptr},
    {"throughput_interval_veh_per_h", MetricColumn::kMetrics,
     &RunMetrics::throughput_interval_veh_per_h, nullptr, nullptr, nullptr},
    {"throughput_up_interval_veh_per_h", MetricColumn::kMetrics,
     &RunMetrics::throughput_up_interval_veh_per_h, nullptr, nullptr, nullptr},
    {"throughput_mid_interval_veh_per_h", MetricColumn::kMetrics,
     &RunMetrics::throughput_mid_interval_veh_per_h, nullptr, nullptr, nullptr},
    {"energy_model", MetricColumn::kEnergyModel, nullptr, nullptr, nullptr, nullptr},
    {"zone_forced_steps", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::zone_forced_steps},
    {"zone_follow_steps", MetricColumn::kCountsCount, nullptr, nullptr, nullptr,
     &RunCounts::zone_follow_steps},
    {"insertion_wait_veh_h", MetricColumn::kMetrics, &RunMetrics::insertion_wait_veh_h, nullptr,
     nullptr, nullptr},
    {"total_time_veh_h", MetricColumn::kMetrics, &RunMetrics::total_time_veh_h, nullptr, nullptr,
     nullptr},
};

std::vector<double> MetricRow(const RunMetrics& m, const RunCounts& c, double wall_s,
                              int64_t seed) {
  std::vector<double> row;
  for (const MetricColumn& k : kMetricColumns) {
    switch (k.kind) {
      case MetricColumn::kMetrics:
        row.push_back(m.*(k.metric));
        break;
      case MetricColumn::kMetricsCount:
        row.push_back(static_cast<double>(m.*(k.metric_count)));
        break;
      case MetricColumn::kCounts:
        row.push_back(c.*(k.count_value));
        break;
      case MetricColumn::kCountsCount:
        row.push_back(static_cast<double>(c.*(k.count)));
        break;
      case MetricColumn::kWall:
        row.push_back(wall_s);
        break;
      case MetricColumn::kSeed:
        row.push_back(static_cast<double>(seed));
        break;
      case MetricColumn::kEnergyModel:
        row.push_back(static_cast<double>(m.energy_model));
        break;
    }
  }
  return row;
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
  util::AtomicOutput out(path);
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
  for (const MetricColumn& c : kMetricColumns) t.columns.push_back(c.name);
  t.rows.push_back(MetricRow(r.metrics, r.counts, r.wall_s, r.seed));
  f.WriteTable("/metrics", t);
  io::H5Table fr;
  fr.columns.assign(std::begin(kAvFrameColumns), std::end(kAvFrameColumns));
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
  RunMetrics m;
  RunCounts c;
  double wall = 0.0;
  for (const MetricColumn& k : kMetricColumns) {
    std::size_t i = 0;
    while (i < t.columns.size() && t.columns[i] != k.name) ++i;
    if (i == t.columns.size())
      throw std::runtime_error(path + ": /metrics has no column " + k.name);
    const double v = t.rows[0][i];
    switch (k.kind) {
      case MetricColumn::kMetrics:
        m.*(k.metric) = v;
        break;
      case MetricColumn::kMetricsCount:
        m.*(k.metric_count) = static_cast<int64_t>(v);
        break;
      case MetricColumn::kCounts:
        c.*(k.count_value) = v;
        break;
      case MetricColumn::kCountsCount:
        c.*(k.count) = static_cast<int64_t>(v);
        break;
      case MetricColumn::kWall:
        wall = v;
        break;
      case MetricColumn::kSeed:
        break;
      case MetricColumn::kEnergyModel:
        m.energy_model = v == 1.0 ? EnergyModel::kPfm2019Rav4 : EnergyModel::kHbefa3;
        break;
    }
  }
  if (wall_s) *wall_s = wall;
  if (counts) *counts = c;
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
  // The zone-end throughput as the paper's table has it (crossing interval, metrics.h).
  std::snprintf(title, sizeof title,
                "%s, seed %lld: %.0f veh/h (crossing interval), %.2f mpg, std %.2f mph",
                r.controller.c_str(), static_cast<long long>(r.seed),
                m.throughput_interval_veh_per_h, m.mpg, m.speed_std_mph);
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
  WriteTargetFigure(prefix + ".target.png", r);
}

std::string FormatComparisonTable(const std::vector<ControllerRuns>& rows,
                                  bool authors_throughput) {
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
  for (PaperRow p : kPaper) {
    // The paper's bottleneck throughput is the authors' crossing-interval one (metrics.h)
    // when asked: its values move to that row.
    if (authors_throughput && p.field == &RunMetrics::throughput_veh_per_h) {
      p.baseline = p.planner = kNan;
    } else if (authors_throughput && p.field == &RunMetrics::throughput_interval_veh_per_h) {
      p.baseline = kPaper[0].baseline;
      p.planner = kPaper[0].planner;
    }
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
  util::AtomicOutput out(path);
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

namespace {

[[noreturn]] void BadRecord(const std::string& path, const std::string& field,
                            const std::string& what) {
  throw InputError(path + ": " + field + ": " + what);
}

std::vector<double> ReadRecord1D(const io::H5File& f, const std::string& path,
                                 const std::string& name) {
  if (!f.Exists(name)) BadRecord(path, name, "missing (not a `vsl microsim` run record?)");
  const io::H5Dataset d = f.ReadDataset(name);
  if (d.dims.size() != 1) BadRecord(path, name, "expected a 1-D dataset");
  return d.data;
}

std::vector<double> ReadRecord2D(const io::H5File& f, const std::string& path,
                                 const std::string& name, std::size_t rows, std::size_t cols) {
  if (!f.Exists(name)) BadRecord(path, name, "missing (not a `vsl microsim` run record?)");
  const io::H5Dataset d = f.ReadDataset(name);
  if (d.dims.size() != 2 || d.dims[0] != rows || d.dims[1] != cols)
    BadRecord(path, name,
              "expected " + std::to_string(rows) + " x " + std::to_string(cols) + " (t_s x x_m)");
  return d.data;
}

}  // namespace

RunRecordCells ReadRunRecordCells(const std::string& path) {
  RunRecordCells r;
  r.path = path;
  std::unique_ptr<io::H5File> f;
  try {
    f = std::make_unique<io::H5File>(io::H5File::Open(path));
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot open as HDF5: " + e.what());
  }
  try {
    r.config_toml = f->ReadStringAttr("/", "config");
    r.controller = f->ReadStringAttr("/", "controller");
  } catch (const std::exception&) {
    BadRecord(path, "/ attributes config, controller",
              "missing (not a `vsl microsim` run record?)");
  }
  try {
    const io::Config c = io::Config::FromString(r.config_toml, path + " (attribute config)");
    r.sim = ParseMicrosimOptions(c);
  } catch (const InputError& e) {
    BadRecord(path, "/ attribute config", e.what());
  }
  for (CellGrid* g : {&r.edie, &r.speed_map}) {
    const std::string base = g == &r.edie ? "/edie" : "/speed_map";
    g->x_m = ReadRecord1D(*f, path, base + "/x_m");
    g->t_s = ReadRecord1D(*f, path, base + "/t_s");
    g->speed_mps = ReadRecord2D(*f, path, base + "/speed_mps", g->nt(), g->nx());
    if (g == &r.edie) {
      g->density_veh_per_m = ReadRecord2D(*f, path, base + "/density_veh_per_m", g->nt(), g->nx());
      g->flow_veh_per_s = ReadRecord2D(*f, path, base + "/flow_veh_per_s", g->nt(), g->nx());
    }
    if (g->nx() < 2 || g->nt() < 1) BadRecord(path, base + "/x_m", "needs at least 2 cells");
  }
  for (std::size_t i = 0; i < r.edie.density_veh_per_m.size(); ++i)
    if (!(r.edie.density_veh_per_m[i] >= 0.0) || !std::isfinite(r.edie.flow_veh_per_s[i]))
      BadRecord(path, "/edie/density_veh_per_m", "a cell is negative or not finite");
  if (!r.probe()) return r;
  if (!f->Exists("/av_frame")) BadRecord(path, "/av_frame", "missing in a probe run");
  const io::H5Table t = f->ReadTable("/av_frame");
  std::vector<std::size_t> col;
  for (const char* n : kAvFrameColumns) {
    std::size_t k = t.columns.size();
    for (std::size_t i = 0; i < t.columns.size(); ++i)
      if (t.columns[i] == n) k = i;
    if (k == t.columns.size()) BadRecord(path, std::string("/av_frame column ") + n, "missing");
    col.push_back(k);
  }
  for (const auto& row : t.rows) {
    AvFrameCell c;
    c.av = static_cast<int>(row[col[0]]);
    c.t_s = row[col[1]];
    c.xi_m = row[col[2]];
    c.av_x_m = row[col[3]];
    c.av_speed_mps = row[col[4]];
    c.av_time_s = row[col[5]];
    c.density_veh_per_m = row[col[6]];
    c.flow_veh_per_s = row[col[7]];
    c.relative_flow_veh_per_s = row[col[8]];
    c.target_mps = row[col[9]];
    r.frame.push_back(c);
  }
  return r;
}

}  // namespace vsl::microsim
