// `vsl calibrate`: the PDE's laws fitted to SUMO's Edie cells (src/microsim/calibration.h).
//
//   vsl calibrate --microsim M.h5 [--microsim P.h5 ...] --out fit.toml
//                 [--skip-entrance-m 1000] [--zone-margin-m 200]
//
// Inputs are `vsl microsim` run records (one controller, one seed: output.h). Runs without
// av.probe_speeds_mps give the FD, the zone and the waves; probe runs give the one-lane AV
// law (one lane) or alpha (several lanes), measured on the FD of the first kind (so at least
// one run without probes is needed). All runs must come from the same corridor (length,
// lanes, zone, speed limit, cell sizes). The fit is printed and written to --out as TOML
// under the config keys it calibrates (configs/microsim*.toml [fd] and [buffer],
// configs/default.toml [road] and [[road.zone]]), each with a comment saying what it is.
//
// Bad input (a missing or unreadable file, a missing dataset or attribute, runs from
// different corridors, too few cells for a fit) -> exit 2 naming the file and field, and
// --out is not written.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/io/hdf5_io.h"
#include "src/microsim/calibration.h"
#include "src/microsim/scenario.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

using microsim::AvFrameCell;
using microsim::CellGrid;

struct Run {
  std::string path;
  microsim::MicrosimOptions sim;
  std::string controller;
  int lanes = 1;
  CellGrid edie, speed_map;
  std::vector<AvFrameCell> frame;
  bool probe() const { return !sim.av.probe_speeds_mps.empty(); }
};

[[noreturn]] void Bad(const std::string& path, const std::string& field, const std::string& what) {
  throw InputError(path + ": " + field + ": " + what);
}

std::vector<double> Read1D(const io::H5File& f, const std::string& path, const std::string& name) {
  if (!f.Exists(name)) Bad(path, name, "missing (not a `vsl microsim` run record?)");
  const io::H5Dataset d = f.ReadDataset(name);
  if (d.dims.size() != 1) Bad(path, name, "expected a 1-D dataset");
  return d.data;
}

std::vector<double> Read2D(const io::H5File& f, const std::string& path, const std::string& name,
                           std::size_t rows, std::size_t cols) {
  if (!f.Exists(name)) Bad(path, name, "missing (not a `vsl microsim` run record?)");
  const io::H5Dataset d = f.ReadDataset(name);
  if (d.dims.size() != 2 || d.dims[0] != rows || d.dims[1] != cols)
    Bad(path, name,
        "expected " + std::to_string(rows) + " x " + std::to_string(cols) + " (t_s x x_m)");
  return d.data;
}

Run Load(const std::string& path) {
  Run r;
  r.path = path;
  std::unique_ptr<io::H5File> f;
  try {
    f = std::make_unique<io::H5File>(io::H5File::Open(path));
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot open as HDF5: " + e.what());
  }
  std::string config;
  try {
    config = f->ReadStringAttr("/", "config");
    r.controller = f->ReadStringAttr("/", "controller");
  } catch (const std::exception&) {
    Bad(path, "/ attributes config, controller", "missing (not a `vsl microsim` run record?)");
  }
  try {
    const io::Config c = io::Config::FromString(config, path + " (attribute config)");
    r.sim = microsim::ParseMicrosimOptions(c);
  } catch (const InputError& e) {
    Bad(path, "/ attribute config", e.what());
  }
  r.lanes = r.sim.lanes;
  for (CellGrid* g : {&r.edie, &r.speed_map}) {
    const std::string base = g == &r.edie ? "/edie" : "/speed_map";
    g->x_m = Read1D(*f, path, base + "/x_m");
    g->t_s = Read1D(*f, path, base + "/t_s");
    g->speed_mps = Read2D(*f, path, base + "/speed_mps", g->nt(), g->nx());
    if (g == &r.edie) {
      g->density_veh_per_m = Read2D(*f, path, base + "/density_veh_per_m", g->nt(), g->nx());
      g->flow_veh_per_s = Read2D(*f, path, base + "/flow_veh_per_s", g->nt(), g->nx());
    }
    if (g->nx() < 2 || g->nt() < 1) Bad(path, base + "/x_m", "needs at least 2 cells");
  }
  for (std::size_t i = 0; i < r.edie.density_veh_per_m.size(); ++i)
    if (!(r.edie.density_veh_per_m[i] >= 0.0) || !std::isfinite(r.edie.flow_veh_per_s[i]))
      Bad(path, "/edie/density_veh_per_m", "a cell is negative or not finite");
  if (r.probe()) {
    if (!f->Exists("/av_frame")) Bad(path, "/av_frame", "missing in a probe run");
    const io::H5Table t = f->ReadTable("/av_frame");
    const char* need[] = {"av",        "t_s",          "xi_m",
                          "av_x_m",    "av_speed_mps", "av_time_s",
                          "density_veh_per_m", "flow_veh_per_s", "relative_flow_veh_per_s",
                          "target_mps"};
    std::vector<std::size_t> col;
    for (const char* n : need) {
      std::size_t k = t.columns.size();
      for (std::size_t i = 0; i < t.columns.size(); ++i)
        if (t.columns[i] == n) k = i;
      if (k == t.columns.size()) Bad(path, std::string("/av_frame column ") + n, "missing");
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
  }
  return r;
}

void SameCorridor(const Run& a, const Run& b) {
  auto diff = [&](const char* key, double x, double y) {
    if (std::fabs(x - y) > 1e-9)
      Bad(b.path, std::string("config ") + key,
          FormatValue(y) + " differs from " + FormatValue(x) + " in " + a.path +
              " (calibrate runs of one corridor)");
  };
  diff("corridor.length_m", a.sim.length_m, b.sim.length_m);
  diff("corridor.lanes", a.lanes, b.lanes);
  diff("corridor.speed_limit_mps", a.sim.speed_limit_mps, b.sim.speed_limit_mps);
  diff("zone.start_m", a.sim.zone.start_m, b.sim.zone.start_m);
  diff("zone.end_m", a.sim.zone.end_m, b.sim.zone.end_m);
  diff("output.edie_dx_m", a.sim.output.edie_dx_m, b.sim.output.edie_dx_m);
  diff("output.edie_dt_s", a.sim.output.edie_dt_s, b.sim.output.edie_dt_s);
  diff("output.av_frame_dx_m", a.sim.output.av_frame_dx_m, b.sim.output.av_frame_dx_m);
}

std::string F(double v, const char* fmt = "%.6g") {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

}  // namespace

int RunCalibrate(int argc, char** argv) {
  CLI::App app{"Fit the PDE's FD, zone law and AV law to `vsl microsim` Edie cells",
               "vsl calibrate"};
  std::vector<std::string> inputs;
  std::string out_path;
  microsim::CalibrationOptions o;
  app.add_option("--microsim", inputs, "a `vsl microsim` run record (repeatable)");
  app.add_option("--out", out_path, "the fit as TOML (config key names)");
  app.add_option("--skip-entrance-m", o.skip_entrance_m,
                 "FD: leave out the cells nearer the corridor's entrance (m)");
  app.add_option("--zone-margin-m", o.zone_margin_m, "FD: leave out the cells this near the zone (m)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (inputs.empty()) throw InputError("--microsim is required (a `vsl microsim` run record)");
  if (out_path.empty()) throw InputError("--out is required");
  try {
    o.Validate();
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--skip-entrance-m / --zone-margin-m: ") + e.what());
  }
  util::CheckOutputPathWritable(out_path, "--out");
  std::vector<Run> runs;
  for (const std::string& p : inputs) {
    runs.push_back(Load(p));
    SameCorridor(runs.front(), runs.back());
  }
  const microsim::MicrosimOptions& sim = runs.front().sim;
  const int lanes = runs.front().lanes;

  // 1. FD from the runs without probes.
  std::vector<double> k, q, kk, qq;
  std::string fd_files;
  for (const Run& r : runs) {
    if (r.probe()) continue;
    microsim::SelectFdCells(r.edie, r.sim, o, &kk, &qq);
    k.insert(k.end(), kk.begin(), kk.end());
    q.insert(q.end(), qq.begin(), qq.end());
    fd_files += (fd_files.empty() ? "" : ", ") + r.path;
  }
  if (fd_files.empty())
    throw InputError(inputs.front() +
                     ": /edie: every input is a probe run (av.probe_speeds_mps); the FD needs "
                     "at least one run without probes");
  microsim::FdFit fd;
  try {
    fd = microsim::FitGreenshields(k, q);
  } catch (const std::invalid_argument& e) {
    throw InputError(fd_files + ": /edie/density_veh_per_m: " + e.what());
  }
  // 2. Zone: the runs without probes, bins concatenated.
  std::vector<double> dis, vz, d1, v1;
  for (const Run& r : runs) {
    if (r.probe()) continue;
    microsim::ZoneSeriesFromCells(r.edie, r.sim, &d1, &v1);
    dis.insert(dis.end(), d1.begin(), d1.end());
    vz.insert(vz.end(), v1.begin(), v1.end());
    dis.push_back(std::numeric_limits<double>::quiet_NaN());  // no window across runs
    vz.push_back(std::numeric_limits<double>::quiet_NaN());
  }
  microsim::ZoneFit zone;
  try {
    zone = microsim::FitZone(dis, vz, sim.speed_limit_mps, fd, o);
  } catch (const std::invalid_argument& e) {
    throw InputError(fd_files + ": /edie/flow_veh_per_s: " + e.what());
  }
  // 3. Waves, per run.
  std::ostringstream waves;
  for (const Run& r : runs) {
    if (r.probe()) continue;
    const microsim::WaveStats w = microsim::CountWaves(r.speed_map, o.skip_entrance_m,
                                                       r.sim.zone.start_m, r.sim.speed_limit_mps, o);
    waves << "#   " << r.path << " (" << r.controller << "): "
          << F(w.cycles_per_location, "%.2f") << " stop-and-go cycles per location (max "
          << F(w.max_cycles, "%.0f") << ", " << w.locations << " locations of "
          << F(r.sim.output.map_dx_m, "%.0f") << " m in [" << F(o.skip_entrance_m, "%.0f") << ", "
          << F(r.sim.zone.start_m, "%.0f") << "] m)\n";
  }
  // 4. Probes: the AV law (one lane) or alpha (several).
  std::vector<AvFrameCell> frame;
  std::string probe_files;
  for (const Run& r : runs) {
    if (!r.probe()) continue;
    frame.insert(frame.end(), r.frame.begin(), r.frame.end());
    probe_files += (probe_files.empty() ? "" : ", ") + r.path;
  }
  bool have_av_law = false, have_alpha = false;
  microsim::AvLawFit law;
  microsim::AlphaFit alpha;
  if (!probe_files.empty() && lanes == 1) {
    std::vector<double> w, h;
    microsim::SelectAvLawCells(frame, sim, o, &w, &h);
    try {
      law = microsim::FitAvLaw(w, h);
    } catch (const std::invalid_argument& e) {
      throw InputError(probe_files + ": /av_frame: " + e.what());
    }
    have_av_law = true;
  } else if (!probe_files.empty()) {
    alpha = microsim::MeasureAlpha(frame, sim, fd, o);
    if (alpha.total_bins == 0)
      throw InputError(probe_files +
                       ": /av_frame: no bin where a probe AV holds traffic up (demand too low or "
                       "probes too fast?)");
    have_alpha = true;
  }

  const double vph = 3600.0;
  std::ostringstream t;
  t << "# vsl calibrate: the PDE's laws fitted to SUMO's Edie cells (src/microsim/calibration.h)\n"
    << "# FD and zone from: " << fd_files << "\n";
  if (!probe_files.empty()) t << "# probes from: " << probe_files << "\n";
  t << "# corridor: " << F(sim.length_m, "%.0f") << " m, " << lanes << " lane(s), zone ["
    << F(sim.zone.start_m, "%.0f") << ", " << F(sim.zone.end_m, "%.0f") << "] m, cells "
    << F(sim.output.edie_dx_m, "%.0f") << " m x " << F(sim.output.edie_dt_s, "%.0f") << " s\n"
    << "#\n# Greenshields FD, least squares of q = gamma rho (1 - rho / rho_max) over " << fd.cells
    << " cells\n#   (x >= " << F(o.skip_entrance_m, "%.0f") << " m, >= "
    << F(o.zone_margin_m, "%.0f") << " m from the zone): RMSE " << F(fd.rmse_veh_per_s * vph, "%.1f")
    << " veh/h, R^2 " << F(fd.r2, "%.3f") << "; capacity gamma rho_max / 4 = "
    << F(fd.capacity_veh_per_s() * vph, "%.0f") << " veh/h (" << F(fd.capacity_veh_per_s() * vph / lanes, "%.0f")
    << " per lane)\n"
    << "[fd]  # the planner's FD (configs/microsim*.toml: one planner lane = the corridor's "
    << lanes << " lane(s))\n"
    << "gamma_mps = " << F(fd.gamma_mps) << "\n"
    << "rho_max_veh_per_m = " << F(fd.rho_max_veh_per_m) << "  # all lanes; per lane "
    << F(fd.rho_max_veh_per_m / lanes) << "\n\n"
    << "[road]  # the PDE corridor (configs/default.toml), all lanes\n"
    << "speed_limit_mps = " << F(fd.gamma_mps) << "\n"
    << "rho_max_veh_per_m = " << F(fd.rho_max_veh_per_m) << "\n\n"
    << "# Zone: " << zone.free_bins << " free and " << zone.congested_bins
    << " congested bins (zone Edie speed < " << F(o.congested_speed_fraction, "%.2g")
    << " x the limit); measured capacity (best " << o.capacity_window_bins << "-bin free mean) "
    << F(zone.capacity_veh_per_s * vph, "%.0f") << " veh/h, dropped discharge "
    << F(zone.dropped_discharge_veh_per_s * vph, "%.0f") << " veh/h ("
    << F(zone.capacity_veh_per_s > 0.0
             ? 100.0 * (1.0 - zone.dropped_discharge_veh_per_s / zone.capacity_veh_per_s)
             : 0.0,
         "%.1f")
    << "% drop).\n# The dynamic-zone law below reproduces them on the FD above: metered capacity "
    << F(zone.law_metered_capacity_veh_per_s * vph, "%.0f") << " veh/h, overloaded discharge "
    << F(zone.law_overloaded_discharge_veh_per_s * vph, "%.0f") << " veh/h.\n"
    << "[[road.zone]]\n"
    << "onset_density_veh_per_m = " << F(zone.onset_density_veh_per_m) << "  # per lane "
    << F(zone.onset_density_veh_per_m / lanes) << "\n"
    << "full_density_veh_per_m = " << F(zone.full_density_veh_per_m)
    << (std::fabs(zone.full_density_veh_per_m - 0.5 * fd.rho_max_veh_per_m) < 1e-12
            ? "  # rho_max / 2; per lane "
            : "  # below rho_max / 2: onset 0 carries more than measured; per lane ")
    << F(zone.full_density_veh_per_m / lanes) << "\n"
    << "congested_speed_limit_mps = " << F(zone.congested_speed_limit_mps) << "\n\n"
    << "[buffer]\n"
    << "metered_capacity_veh_per_s = " << F(zone.capacity_veh_per_s)
    << "  # measured, all lanes\n";
  if (have_alpha) {
    t << "alpha = " << F(alpha.alpha_mean)
      << "  # measured: flow past a slow AV / F_1(w) on the FD above, " << alpha.total_bins
      << " bins (the PDE assumes 0.75)\n";
    for (std::size_t i = 0; i < alpha.probe_speed_mps.size(); ++i)
      t << "#   probe target " << F(alpha.probe_speed_mps[i], "%.1f") << " m/s: alpha "
        << F(alpha.alpha[i], "%.3f") << " +- " << F(alpha.alpha_std[i], "%.3f") << " ("
        << alpha.bins[i] << " bins)\n";
  }
  if (have_av_law) {
    t << "\n# One-lane AV law: flow behind an AV at w is w / (s0 + l + w T); least squares of the\n"
      << "# spacing behind probe AVs, " << law.cells << " cells at AV speeds "
      << F(law.min_speed_mps, "%.1f") << "-" << F(law.max_speed_mps, "%.1f") << " m/s, RMSE "
      << F(law.rmse_m, "%.2f") << " m. At 2, 5, 10 m/s: " << F(law.FlowBehind(2.0) * vph, "%.0f") << ", "
      << F(law.FlowBehind(5.0) * vph, "%.0f") << ", " << F(law.FlowBehind(10.0) * vph, "%.0f")
      << " veh/h.\n"
      << "[av]  # the PDE env's AVs (configs/onelane.toml); the planner's [buffer] takes the\n"
      << "      # same two keys with av_law = \"car_following\" (configs/microsim.toml)\n"
      << "law = \"car_following\"\n"
      << "jam_spacing_m = " << F(law.jam_spacing_m) << "  # s0 + l\n"
      << "time_headway_s = " << F(law.time_headway_s) << "  # T\n";
  }
  if (zone.congested_bins > 0)
    t << "\n[analysis]  # `vsl analyze` on a microsim config: the bound's dropped discharge\n"
      << "dropped_discharge_veh_per_s = " << F(zone.dropped_discharge_veh_per_s)
      << "  # measured, all lanes (" << F(zone.dropped_discharge_veh_per_s * vph, "%.0f")
      << " veh/h)\n"
      << (zone.dropped_discharge_veh_per_s > zone.capacity_veh_per_s
              ? "# Above the measured capacity: no free bin loaded the zone to capacity (the\n"
                "# capacity above is the demand's), so `vsl analyze` rejects this pair; fit runs\n"
                "# whose free phase reaches breakdown.\n"
              : "");
  t << "\n# Waves upstream of the zone (a cycle: below "
    << F(o.wave_low_fraction * sim.speed_limit_mps, "%.0f") << " m/s after above "
    << F(o.wave_high_fraction * sim.speed_limit_mps, "%.0f") << " m/s):\n"
    << waves.str();
  const std::string text = t.str();
  util::WriteFileAtomic(out_path, text);
  std::printf("%s", text.c_str());
  return 0;
}

}  // namespace vsl::tools
