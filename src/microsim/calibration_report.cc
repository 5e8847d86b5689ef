// `vsl calibrate`'s fits, fragment and twin; see calibration_report.h.
#include "src/microsim/calibration_report.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

[[noreturn]] void Bad(const std::string& path, const std::string& field, const std::string& what) {
  throw InputError(path + ": " + field + ": " + what);
}

void SameCorridor(const RunRecordCells& a, const RunRecordCells& b) {
  auto diff = [&](const char* key, double x, double y) {
    if (std::fabs(x - y) > 1e-9)
      Bad(b.path, std::string("config ") + key,
          FormatValue(y) + " differs from " + FormatValue(x) + " in " + a.path +
              " (calibrate runs of one corridor)");
  };
  diff("corridor.length_m", a.sim.length_m, b.sim.length_m);
  diff("corridor.lanes", a.sim.lanes, b.sim.lanes);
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

// Full precision (round trip): the twin's numbers are read back by the env.
std::string R(double v) { return F(v, "%.17g"); }

std::string Array(const std::vector<double>& v, int per_line = 4) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i > 0) s += ",";
    s += (i % per_line == 0 && v.size() > static_cast<std::size_t>(per_line)) ? "\n  " : " ";
    s += R(v[i]);
  }
  return s + (v.size() > static_cast<std::size_t>(per_line) ? "\n]" : " ]");
}

}  // namespace

Calibration Calibrate(const std::vector<RunRecordCells>& runs, const CalibrationOptions& o) {
  if (runs.empty()) throw InputError("--microsim is required (a `vsl microsim` run record)");
  for (const RunRecordCells& r : runs) SameCorridor(runs.front(), r);
  Calibration c;
  c.sim = runs.front().sim;
  c.config_toml = runs.front().config_toml;
  c.lanes = c.sim.lanes;
  const bool authors = c.sim.zone.kind == ZoneLawKind::kIdmEquilibrium;
  // 1. FD from the runs without probes.
  std::vector<double> k, q, kk, qq;
  std::string fd_files;
  for (const RunRecordCells& r : runs) {
    if (r.probe()) continue;
    SelectFdCells(r.edie, r.sim, o, &kk, &qq);
    k.insert(k.end(), kk.begin(), kk.end());
    q.insert(q.end(), qq.begin(), qq.end());
    c.fd_files.push_back(r.path);
    fd_files += (fd_files.empty() ? "" : ", ") + r.path;
  }
  if (fd_files.empty())
    throw InputError(runs.front().path +
                     ": /edie: every input is a probe run (av.probe_speeds_mps); the FD needs "
                     "at least one run without probes");
  std::string fd_error;
  try {
    c.fd = FitGreenshields(k, q);
  } catch (const std::invalid_argument& e) {
    fd_error = e.what();
  }
  if (authors) {
    try {
      c.twin_fd = FitGreenshieldsAtJam(k, q, c.lanes * c.sim.zone.idm.JamDensity());
    } catch (const std::invalid_argument& e) {
      throw InputError(fd_files + ": /edie/density_veh_per_m: " + e.what());
    }
    if (!fd_error.empty()) {
      c.fd = c.twin_fd;
      c.fd_at_jam = true;
    }
  } else {
    if (!fd_error.empty()) throw InputError(fd_files + ": /edie/density_veh_per_m: " + fd_error);
    c.twin_fd = c.fd;
  }
  // 2. Zone: the runs without probes, bins concatenated.
  std::vector<double> dis, vz, d1, v1;
  for (const RunRecordCells& r : runs) {
    if (r.probe()) continue;
    ZoneSeriesFromCells(r.edie, r.sim, &d1, &v1);
    dis.insert(dis.end(), d1.begin(), d1.end());
    vz.insert(vz.end(), v1.begin(), v1.end());
    dis.push_back(std::numeric_limits<double>::quiet_NaN());  // no window across runs
    vz.push_back(std::numeric_limits<double>::quiet_NaN());
  }
  try {
    c.zone = FitZone(dis, vz, c.sim.speed_limit_mps, c.fd, o);
  } catch (const std::invalid_argument& e) {
    throw InputError(fd_files + ": /edie/flow_veh_per_s: " + e.what());
  }
  if (authors) {
    c.tabulated = true;
    c.table = TabulateAuthorsZoneLaw(c.sim.zone, c.twin_fd.rho_max_veh_per_m, c.twin_fd.gamma_mps);
  }
  // 3. Waves, per run.
  std::ostringstream waves;
  for (const RunRecordCells& r : runs) {
    if (r.probe()) continue;
    const WaveStats w =
        CountWaves(r.speed_map, o.skip_entrance_m, r.sim.zone.start_m, r.sim.speed_limit_mps, o);
    waves << "#   " << r.path << " (" << r.controller << "): " << F(w.cycles_per_location, "%.2f")
          << " stop-and-go cycles per location (max " << F(w.max_cycles, "%.0f") << ", "
          << w.locations << " locations of " << F(r.sim.output.map_dx_m, "%.0f") << " m in ["
          << F(o.skip_entrance_m, "%.0f") << ", " << F(r.sim.zone.start_m, "%.0f") << "] m)\n";
  }
  c.waves = waves.str();
  // 4. Probes: the AV law (one lane) or alpha (several).
  std::vector<AvFrameCell> frame;
  std::string probe_files;
  for (const RunRecordCells& r : runs) {
    if (!r.probe()) continue;
    frame.insert(frame.end(), r.frame.begin(), r.frame.end());
    c.probe_files.push_back(r.path);
    probe_files += (probe_files.empty() ? "" : ", ") + r.path;
  }
  if (!probe_files.empty() && c.lanes == 1) {
    std::vector<double> w, h;
    SelectAvLawCells(frame, c.sim, o, &w, &h);
    try {
      c.av_law = FitAvLaw(w, h);
    } catch (const std::invalid_argument& e) {
      throw InputError(probe_files + ": /av_frame: " + e.what());
    }
    c.have_av_law = true;
  } else if (!probe_files.empty()) {
    c.alpha = MeasureAlpha(frame, c.sim, c.fd, o);
    if (c.alpha.total_bins == 0)
      throw InputError(probe_files +
                       ": /av_frame: no bin where a probe AV holds traffic up (demand too low or "
                       "probes too fast?)");
    c.have_alpha = true;
  }
  return c;
}

namespace {
std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}
}  // namespace

std::string CalibrationReportToml(const Calibration& c, const CalibrationOptions& o) {
  const MicrosimOptions& sim = c.sim;
  const int lanes = c.lanes;
  const FdFit& fd = c.fd;
  const ZoneFit& zone = c.zone;
  const double vph = 3600.0;
  std::ostringstream t;
  t << "# vsl calibrate: the PDE's laws fitted to SUMO's Edie cells (src/microsim/calibration.h)\n"
    << "# FD and zone from: " << Join(c.fd_files) << "\n";
  if (!c.probe_files.empty()) t << "# probes from: " << Join(c.probe_files) << "\n";
  t << "# corridor: " << F(sim.length_m, "%.0f") << " m, " << lanes << " lane(s), zone ["
    << F(sim.zone.start_m, "%.0f") << ", " << F(sim.zone.end_m, "%.0f") << "] m, cells "
    << F(sim.output.edie_dx_m, "%.0f") << " m x " << F(sim.output.edie_dt_s, "%.0f") << " s\n"
    << "#\n";
  if (c.fd_at_jam)
    t << "# Greenshields FD with the jam density fixed at the humans' IDM jam density lanes /\n"
      << "# (s0 + l) (the cells are all free flow: no two-parameter fit), least squares of\n"
      << "# q = gamma rho (1 - rho / rho_max) over " << fd.cells << " cells\n";
  else
    t << "# Greenshields FD, least squares of q = gamma rho (1 - rho / rho_max) over " << fd.cells
      << " cells\n";
  t << "#   (x >= " << F(o.skip_entrance_m, "%.0f") << " m, >= " << F(o.zone_margin_m, "%.0f")
    << " m from the zone): RMSE " << F(fd.rmse_veh_per_s * vph, "%.1f") << " veh/h, R^2 "
    << F(fd.r2, "%.3f")
    << "; capacity gamma rho_max / 4 = " << F(fd.capacity_veh_per_s() * vph, "%.0f") << " veh/h ("
    << F(fd.capacity_veh_per_s() * vph / lanes, "%.0f") << " per lane)\n"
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
    << "metered_capacity_veh_per_s = " << F(zone.capacity_veh_per_s) << "  # measured, all lanes\n";
  if (c.have_alpha) {
    const AlphaFit& alpha = c.alpha;
    t << "alpha = " << F(alpha.alpha_mean)
      << "  # measured: flow past a slow AV / F_1(w) on the FD above, " << alpha.total_bins
      << " bins (the PDE assumes 0.75)\n";
    for (std::size_t i = 0; i < alpha.probe_speed_mps.size(); ++i)
      t << "#   probe target " << F(alpha.probe_speed_mps[i], "%.1f") << " m/s: alpha "
        << F(alpha.alpha[i], "%.3f") << " +- " << F(alpha.alpha_std[i], "%.3f") << " ("
        << alpha.bins[i] << " bins)\n";
  }
  if (c.have_av_law) {
    const AvLawFit& law = c.av_law;
    t << "\n# One-lane AV law: flow behind an AV at w is w / (s0 + l + w T); least squares of the\n"
      << "# spacing behind probe AVs, " << law.cells << " cells at AV speeds "
      << F(law.min_speed_mps, "%.1f") << "-" << F(law.max_speed_mps, "%.1f") << " m/s, RMSE "
      << F(law.rmse_m, "%.2f") << " m. At 2, 5, 10 m/s: " << F(law.FlowBehind(2.0) * vph, "%.0f")
      << ", " << F(law.FlowBehind(5.0) * vph, "%.0f") << ", "
      << F(law.FlowBehind(10.0) * vph, "%.0f") << " veh/h.\n"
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
    << c.waves;
  return t.str();
}

namespace {

constexpr double kVph = 3600.0;

// The twin needs a flow world and a base env config with the tables it copies.
void CheckTwinInputs(const Calibration& c, const io::Config& base, const std::string& base_name) {
  const MicrosimOptions& sim = c.sim;
  if (sim.demand.platoon)
    throw InputError(Join(c.fd_files) +
                     ": config demand.mode: \"platoon\" has no PDE twin (the env's demand is "
                     "a piecewise-linear inflow); calibrate a twin from \"flow\" runs");
  for (const char* t : {"observation", "control", "agent", "train", "reward"})
    if (!base.root().GetTable(t))
      throw InputError(base_name + ": missing table [" + std::string(t) +
                       "] (the twin takes it from the base env config)");
}

// The header comment and [calibration]: where the twin comes from.
void WriteTwinHeader(const Calibration& c, const std::string& base_name, std::ostringstream& t) {
  const MicrosimOptions& sim = c.sim;
  t << "# The PDE twin of a `vsl microsim` world, written by `vsl calibrate --twin-out`\n"
    << "# (src/microsim/calibration_report.h); nothing in it is copied by hand.\n"
    << "# Run records (none runs: FD and zone): " << Join(c.fd_files) << "\n";
  if (!c.probe_files.empty()) t << "# Probe runs (AV law): " << Join(c.probe_files) << "\n";
  t << "# Base env config (observation pipeline, agent, training): " << base_name << "\n"
    << "# World: " << F(sim.length_m, "%.0f") << " m, " << c.lanes << " lane(s), zone ["
    << F(sim.zone.start_m, "%.0f") << ", " << F(sim.zone.end_m, "%.0f") << "] m, zone law "
    << ZoneLawKindName(sim.zone.kind) << ".\n";
  // [calibration]: the same, as keys, so that a training run's config.toml keeps them.
  t << "\n[calibration]\n"
    << "world = \"" << ZoneLawKindName(sim.zone.kind) << " zone, " << c.lanes << " lane(s), "
    << F(sim.length_m, "%.0f") << " m\"\n"
    << "run_records = \"" << Join(c.fd_files) << "\"\n";
  if (!c.probe_files.empty()) t << "probe_records = \"" << Join(c.probe_files) << "\"\n";
  t << "base_config = \"" << base_name << "\"\n";
}

// [road] (the Greenshields fit) and [[road.zone]] (the tabulated or the fitted zone law).
void WriteTwinRoad(const Calibration& c, std::ostringstream& t) {
  const MicrosimOptions& sim = c.sim;
  const FdFit& fd = c.twin_fd;
  const double vph = kVph;
  const double cell_m = 100.0;
  const int cells = static_cast<int>(std::lround(sim.length_m / cell_m));
  // [road] and [[road.zone]].
  t << "\n# Greenshields FD over " << fd.cells << " Edie cells (RMSE "
    << F(fd.rmse_veh_per_s * vph, "%.1f") << " veh/h, R^2 " << F(fd.r2, "%.3f") << "), all lanes"
    << (c.tabulated ? ";\n# rho_max fixed at the humans' IDM jam density lanes / (s0 + l)" : "")
    << "; capacity " << F(fd.capacity_veh_per_s() * vph, "%.0f") << " veh/h.\n"
    << "[road]\n"
    << "length_m = " << R(sim.length_m) << "\n"
    << "cells = " << cells << "\n"
    << "rho_max_veh_per_m = " << R(fd.rho_max_veh_per_m) << "\n"
    << "speed_limit_mps = " << R(fd.gamma_mps) << "\n\n";
  t << "[[road.zone]]\n"
    << "start_m = " << R(sim.zone.start_m) << "\n"
    << "end_m = " << R(sim.zone.end_m) << "\n"
    << "speed_limit_mps = " << R(fd.gamma_mps) << "\n"
    << "dynamic = true\n";
  if (c.tabulated) {
    const ZoneTable& z = c.table;
    t << "# The authors' law V_BN = c v_e(k) (c = " << F(sim.zone.coefficient) << "), tabulated:\n"
      << "#   gamma_z(rho) = V_BN(rho / lanes) / (1 - rho / rho_max),\n"
      << "# so that the zone's speed at its mean density is V_BN and its flux rho V_BN\n"
      << "# (docs/theory.md, \"The authors' zone law in the PDE\"). " << z.density_veh_per_m.size()
      << " points; the largest\n# flux error of the interpolation is "
      << F(z.max_flux_error_veh_per_s * vph, "%.3g") << " veh/h at "
      << F(z.max_error_density_veh_per_m * 1000.0, "%.1f") << " veh/km (static peak "
      << F(z.peak_flux_veh_per_s * vph, "%.1f") << " veh/h);\n# " << z.capped_points
      << " point(s) capped at the zone's limit.\n"
      << "table_density_veh_per_m = " << Array(z.density_veh_per_m) << "\n"
      << "table_speed_mps = " << Array(z.speed_mps) << "\n\n";
  } else {
    const ZoneFit& z = c.zone;
    t << "# Fitted piecewise-linear law: measured capacity "
      << F(z.capacity_veh_per_s * vph, "%.0f") << " veh/h, dropped discharge "
      << F(z.dropped_discharge_veh_per_s * vph, "%.0f") << " veh/h;\n# on this FD the law meters "
      << F(z.law_metered_capacity_veh_per_s * vph, "%.0f") << " veh/h and discharges "
      << F(z.law_overloaded_discharge_veh_per_s * vph, "%.0f") << " veh/h overloaded.\n"
      << "onset_density_veh_per_m = " << R(z.onset_density_veh_per_m) << "\n"
      << "full_density_veh_per_m = " << R(z.full_density_veh_per_m) << "\n"
      << "congested_speed_limit_mps = " << R(z.congested_speed_limit_mps) << "\n\n";
  }
}

// [boundary], [demand] (the world's flows, the on-ramp's added) and [episode] (its
// duration, the free-flow density of the first demand on the fitted FD).
void WriteTwinDemand(const Calibration& c, std::ostringstream& t) {
  const MicrosimOptions& sim = c.sim;
  const FdFit& fd = c.twin_fd;
  const double vph = kVph;
  t << "[boundary]\nupstream = \"inflow\"\ninflow_veh_per_s = 0.0\ndownstream = \"open\"\n\n";
  // [demand]: the world's flows, all lanes, plus the on-ramp's (it joins at the zone's start).
  std::vector<double> inflow;
  for (double ts : sim.demand.times_s) {
    double qh = sim.demand.FlowAt(ts);
    if (sim.ramps.enabled) qh += sim.ramps.OnFlowAt(sim.demand.times_s, ts);
    inflow.push_back(qh / vph);
  }
  t << "# The world's demand (demand.flow_veh_per_h / 3600"
    << (sim.ramps.enabled ? ",\n# plus the on-ramp's ramps.on_flow_veh_per_h, which joins at the "
                            "zone's start: the PDE road\n# has one entrance"
                          : "")
    << "); no per-episode draw: the world has none.\n"
    << "[demand]\n"
    << "times_s = " << Array(sim.demand.times_s) << "\n"
    << "inflow_veh_per_s = " << Array(inflow) << "\n"
    << "level_min = 1.0\nlevel_max = 1.0\ntime_shift_max_s = 0.0\n\n";
  // [episode]: the world's duration; the free-flow density of the first demand on the FD.
  const double q0 = inflow.front();
  const double disc = 1.0 - 4.0 * q0 / (fd.gamma_mps * fd.rho_max_veh_per_m);
  if (!(disc >= 0.0))
    throw InputError(Join(c.fd_files) + ": config demand.flow_veh_per_h: the first demand " +
                     F(q0 * vph) + " veh/h exceeds the fitted FD's capacity " +
                     F(fd.capacity_veh_per_s() * vph) + " veh/h");
  const double rho0 = 0.5 * fd.rho_max_veh_per_m * (1.0 - std::sqrt(disc));
  t << "# The world's duration; the corridor starts at the free-flow density of the first\n"
    << "# demand (SUMO's crossing-interval metrics leave out the filling of the empty road).\n"
    << "[episode]\n"
    << "duration_s = " << R(sim.duration_s) << "\n"
    << "initial_density_min_veh_per_m = " << R(rho0) << "\n"
    << "initial_density_max_veh_per_m = " << R(rho0) << "\n"
    << "severity_min = 1.0\nseverity_max = 1.0\nterminate_on_queue_veh = 0.0\n\n";
}

// [av]: one lane, the car-following law (probe fit, the world's planner, or the humans' IDM);
// more lanes, alpha (probe fit, the world's [buffer], or the base's [av]).
void WriteTwinAv(const Calibration& c, const io::Config& world, const io::Config& base,
                 const std::string& base_name, std::ostringstream& t) {
  const MicrosimOptions& sim = c.sim;
  // [av].
  t << "[av]\npenetration = " << R(sim.demand.av_share) << "\n";
  if (c.lanes == 1) {
    // The probe fit; else the law the world's planner designs with; else the humans' IDM.
    double s = sim.zone.idm.min_gap_m + sim.zone.idm.length_m;
    double T = sim.zone.idm.time_headway_s;
    std::string from = "the humans' IDM: s = s0 + l, T";
    const auto wb = world.root().GetTable("buffer");
    if (c.have_av_law) {
      s = c.av_law.jam_spacing_m;
      T = c.av_law.time_headway_s;
      from = "probe fit";
    } else if (wb && wb->Has("jam_spacing_m") && wb->Has("time_headway_s")) {
      s = wb->GetDouble("jam_spacing_m");
      T = wb->GetDouble("time_headway_s");
      from = "the world's planner, [buffer] jam_spacing_m and time_headway_s";
    }
    t << "# One lane: nobody passes an AV; its platoon flows at w / (s + w T)\n# (" << from
      << ").\n"
      << "law = \"car_following\"\npassing = false\n"
      << "jam_spacing_m = " << R(s) << "\n"
      << "time_headway_s = " << R(T) << "\n\n";
  } else {
    double alpha = 0.0;
    std::string from;
    if (c.have_alpha) {
      alpha = c.alpha.alpha_mean;
      from = "probe fit";
    } else if (auto b = world.root().GetTable("buffer"); b && b->Has("alpha")) {
      alpha = b->GetDouble("alpha");
      from = "the world's [buffer] alpha";
    } else if (auto a = base.root().GetTable("av"); a && a->Has("alpha")) {
      alpha = a->GetDouble("alpha");
      from = base_name + " [av] alpha";
    }
    t << "law = \"alpha\"\n";
    if (alpha > 0.0) t << "alpha = " << R(alpha) << "  # " << from << "\n";
    t << "\n";
  }
}

// The base's [control], [observation], ... with the world's interval and measurements, and
// the world's planner tables.
void WriteTwinPlannerTables(const Calibration& c, const io::Config& world, const io::Config& base,
                            const std::string& base_name, std::ostringstream& t) {
  const MicrosimOptions& sim = c.sim;
  // [control] and [observation]: the base's ([output] is not taken: its run_dir is the base's),
  // with the world's interval, latency, segments and pings.
  const std::vector<std::string> sets = {
      "control.interval_s=" + R(sim.observation.interval_s),
      "observation.latency_s=" + R(sim.observation.latency_s),
      "observation.segment_length_m=" + R(sim.observation.segment_length_m),
      std::string("observation.pings=") + (sim.observation.pings ? "true" : "false")};
  const io::Config base_set = io::Config::FromString(base.ToToml(), base_name, sets);
  t << "# From " << base_name << " (observation.latency_s, segment_length_m, pings and\n"
    << "# control.interval_s: the world's):\n"
    << base_set.TablesToToml({"control", "observation", "reward", "agent", "train", "eval"});
  // The deployed planner's tables (the world's), so that the env plans as `vsl microsim` does.
  const std::vector<std::string> planner_tables = {"action", "planner",    "smoothing", "fd",
                                                   "buffer", "bottleneck", "mpc",       "guard"};
  t << "# The world's planner, as `vsl microsim` deploys it (without the AV-law keys of its\n"
    << "# [buffer], which the env takes from [av], and its corridor keys):\n"
    << world.TablesToToml(planner_tables,
                          {"buffer.av_law", "buffer.jam_spacing_m", "buffer.time_headway_s",
                           "buffer.alpha", "planner.start_m", "planner.end_m",
                           "planner.grid_step_m", "planner.lanes", "planner.lane_nums"});
  if (!world.root().GetTable("action"))
    t << "# The world has no [action]: the base's.\n" << base.TablesToToml({"action"});
}

}  // namespace

std::string TwinConfigToml(const Calibration& c, const io::Config& base,
                           const std::string& base_name) {
  CheckTwinInputs(c, base, base_name);
  const io::Config world = io::Config::FromString(c.config_toml, c.fd_files.front() + " (config)");
  std::ostringstream t;
  WriteTwinHeader(c, base_name, t);
  WriteTwinRoad(c, t);
  WriteTwinDemand(c, t);
  WriteTwinAv(c, world, base, base_name, t);
  WriteTwinPlannerTables(c, world, base, base_name, t);
  return t.str();
}

}  // namespace vsl::microsim
