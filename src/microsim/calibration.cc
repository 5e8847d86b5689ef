#include "src/microsim/calibration.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include "src/model/dynamic_zone.h"

namespace vsl::microsim {
namespace {

bool Occupied(double density) { return std::isfinite(density) && density > 0.0; }

}  // namespace

void CalibrationOptions::Validate() const {
  auto bad = [](const char* what) {
    throw std::invalid_argument(std::string("calibration: ") + what);
  };
  if (!(skip_entrance_m >= 0.0)) bad("skip_entrance_m must be >= 0");
  if (!(zone_margin_m >= 0.0)) bad("zone_margin_m must be >= 0");
  if (!(congested_speed_fraction > 0.0 && congested_speed_fraction < 1.0))
    bad("congested_speed_fraction must be in (0, 1)");
  if (capacity_window_bins < 1) bad("capacity_window_bins must be >= 1");
  if (!(follow_speed_tolerance_mps > 0.0)) bad("follow_speed_tolerance_mps must be > 0");
  if (!(max_probe_speed_fraction > 0.0 && max_probe_speed_fraction <= 1.0))
    bad("max_probe_speed_fraction must be in (0, 1]");
  if (!(active_density_ratio >= 1.0)) bad("active_density_ratio must be >= 1");
  if (!(wave_low_fraction > 0.0 && wave_high_fraction > wave_low_fraction &&
        wave_high_fraction < 1.0))
    bad("need 0 < wave_low_fraction < wave_high_fraction < 1");
}

FdFit FitGreenshields(const std::vector<double>& density, const std::vector<double>& flow) {
  if (density.size() != flow.size())
    throw std::invalid_argument("FitGreenshields: density and flow differ in size");
  // q = a u + c w with u = rho, w = -rho^2: normal equations of the 2 x 2 least squares.
  double suu = 0.0, suw = 0.0, sww = 0.0, suq = 0.0, swq = 0.0, sq = 0.0, sqq = 0.0, kmax = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double r = density[i], q = flow[i];
    if (!(std::isfinite(r) && std::isfinite(q))) continue;
    const double u = r, w = -r * r;
    suu += u * u;
    suw += u * w;
    sww += w * w;
    suq += u * q;
    swq += w * q;
    sq += q;
    sqq += q * q;
    kmax = std::max(kmax, r);
    ++n;
  }
  if (n < 3) throw std::invalid_argument("FitGreenshields: fewer than 3 cells");
  const double det = suu * sww - suw * suw;
  if (!(std::fabs(det) > 0.0))
    throw std::invalid_argument("FitGreenshields: all cells at one density, no fit");
  const double a = (suq * sww - swq * suw) / det;
  const double c = (suu * swq - suw * suq) / det;
  // A jam density far beyond the densest cell is no fit of a congested branch either.
  if (!(a > 0.0 && c > 0.0 && a / c <= 10.0 * kmax))
    throw std::invalid_argument(
        "FitGreenshields: the cells give no concave flow-density parabola (no congested "
        "cells?): gamma = " +
        std::to_string(a) + " m/s, rho_max = " + std::to_string(c > 0.0 ? a / c : 0.0) +
        " veh/m against a densest cell of " + std::to_string(kmax) + " veh/m");
  FdFit f;
  f.gamma_mps = a;
  f.rho_max_veh_per_m = a / c;
  f.cells = n;
  double sse = 0.0;
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double r = density[i], q = flow[i];
    if (!(std::isfinite(r) && std::isfinite(q))) continue;
    const double e = q - (a * r - c * r * r);
    sse += e * e;
  }
  f.rmse_veh_per_s = std::sqrt(sse / static_cast<double>(n));
  const double sst = sqq - sq * sq / static_cast<double>(n);
  f.r2 = sst > 0.0 ? 1.0 - sse / sst : 1.0;
  return f;
}

FdFit FitGreenshieldsAtJam(const std::vector<double>& density, const std::vector<double>& flow,
                           double rho_max_veh_per_m) {
  if (density.size() != flow.size())
    throw std::invalid_argument("FitGreenshieldsAtJam: density and flow differ in size");
  if (!(rho_max_veh_per_m > 0.0 && std::isfinite(rho_max_veh_per_m)))
    throw std::invalid_argument("FitGreenshieldsAtJam: rho_max must be finite and > 0");
  double sgq = 0.0, sgg = 0.0, sq = 0.0, sqq = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double r = density[i], q = flow[i];
    if (!(std::isfinite(r) && std::isfinite(q))) continue;
    const double g = r * (1.0 - r / rho_max_veh_per_m);
    sgq += g * q;
    sgg += g * g;
    sq += q;
    sqq += q * q;
    ++n;
  }
  if (n < 1 || !(sgg > 0.0)) throw std::invalid_argument("FitGreenshieldsAtJam: no occupied cell");
  FdFit f;
  f.gamma_mps = sgq / sgg;
  if (!(f.gamma_mps > 0.0))
    throw std::invalid_argument("FitGreenshieldsAtJam: gamma = " + std::to_string(f.gamma_mps) +
                                " m/s is not > 0");
  f.rho_max_veh_per_m = rho_max_veh_per_m;
  f.cells = n;
  double sse = 0.0;
  for (std::size_t i = 0; i < density.size(); ++i) {
    const double r = density[i], q = flow[i];
    if (!(std::isfinite(r) && std::isfinite(q))) continue;
    const double e = q - f.gamma_mps * r * (1.0 - r / rho_max_veh_per_m);
    sse += e * e;
  }
  f.rmse_veh_per_s = std::sqrt(sse / static_cast<double>(n));
  const double sst = sqq - sq * sq / static_cast<double>(n);
  f.r2 = sst > 0.0 ? 1.0 - sse / sst : 1.0;
  return f;
}

ZoneTable TabulateAuthorsZoneLaw(const ZoneLaw& law, double rho_max_veh_per_m,
                                 double speed_limit_mps, int points) {
  if (law.kind != ZoneLawKind::kIdmEquilibrium)
    throw std::invalid_argument("TabulateAuthorsZoneLaw: the zone law is not idm_equilibrium");
  if (points < 2) throw std::invalid_argument("TabulateAuthorsZoneLaw: points must be >= 2");
  const double lanes = law.lanes;
  const double jam = lanes * law.idm.JamDensity();
  // gamma_z(rho) = V_BN(rho / lanes) / (1 - rho / rho_max), capped; at rho_max itself the
  // limit c (s0 + l) / T when rho_max is the IDM jam density (else the cap).
  auto gamma_z = [&](double r) {
    const double room = 1.0 - r / rho_max_veh_per_m;
    double g;
    if (room > 0.0) {
      g = law.SpeedLimitAt(r / lanes) / room;
    } else if (std::fabs(rho_max_veh_per_m - jam) <= 1e-12 * jam) {
      g = law.coefficient * (law.idm.min_gap_m + law.idm.length_m) / law.idm.time_headway_s;
    } else {
      g = speed_limit_mps;
    }
    return std::min(g, speed_limit_mps);
  };
  ZoneTable t;
  for (int i = 0; i < points; ++i) {
    const double r = i == points - 1 ? rho_max_veh_per_m : rho_max_veh_per_m * i / (points - 1);
    const double g = gamma_z(r);
    const double room = 1.0 - r / rho_max_veh_per_m;
    if (room > 0.0 && law.SpeedLimitAt(r / lanes) / room > speed_limit_mps) ++t.capped_points;
    t.density_veh_per_m.push_back(r);
    t.speed_mps.push_back(g);
  }
  // The error of the tabulated law (linear interpolation, as model::DynamicZoneSpeed).
  const int scan = 16 * (points - 1);
  std::size_t seg = 0;
  for (int i = 0; i <= scan; ++i) {
    const double r = rho_max_veh_per_m * i / scan;
    while (seg + 2 < t.density_veh_per_m.size() && r > t.density_veh_per_m[seg + 1]) ++seg;
    const double k0 = t.density_veh_per_m[seg], k1 = t.density_veh_per_m[seg + 1];
    const double s = std::clamp((r - k0) / (k1 - k0), 0.0, 1.0);
    const double g = t.speed_mps[seg] + s * (t.speed_mps[seg + 1] - t.speed_mps[seg]);
    const double pde = g * r * (1.0 - r / rho_max_veh_per_m);
    const double sumo = r * law.SpeedLimitAt(r / lanes);
    t.peak_flux_veh_per_s = std::max(t.peak_flux_veh_per_s, sumo);
    if (std::fabs(pde - sumo) > t.max_flux_error_veh_per_s) {
      t.max_flux_error_veh_per_s = std::fabs(pde - sumo);
      t.max_error_density_veh_per_m = r;
    }
  }
  return t;
}

ZoneFit FitZone(const std::vector<double>& discharge, const std::vector<double>& zone_speed,
                double speed_limit_mps, const FdFit& fd, const CalibrationOptions& o) {
  if (discharge.size() != zone_speed.size())
    throw std::invalid_argument("FitZone: discharge and zone speed differ in size");
  ZoneFit z;
  const double v_c = o.congested_speed_fraction * speed_limit_mps;
  std::vector<int> state(discharge.size(), -1);  // -1 no data, 0 free, 1 congested
  double drop_sum = 0.0;
  for (std::size_t t = 0; t < discharge.size(); ++t) {
    if (!(std::isfinite(discharge[t]) && std::isfinite(zone_speed[t]))) continue;
    state[t] = zone_speed[t] < v_c ? 1 : 0;
    if (state[t] == 1) {
      drop_sum += discharge[t];
      ++z.congested_bins;
    } else {
      ++z.free_bins;
    }
  }
  const std::size_t w = static_cast<std::size_t>(o.capacity_window_bins);
  bool found = false;
  for (std::size_t t = 0; t + w <= discharge.size(); ++t) {
    double s = 0.0;
    bool ok = true;
    for (std::size_t k = t; k < t + w; ++k) {
      if (state[k] != 0) {
        ok = false;
        break;
      }
      s += discharge[k];
    }
    if (!ok) continue;
    z.capacity_veh_per_s = std::max(z.capacity_veh_per_s, s / static_cast<double>(w));
    found = true;
  }
  if (!found)
    throw std::invalid_argument("FitZone: no " + std::to_string(w) +
                                " consecutive free time bins at the zone: no capacity");
  z.dropped_discharge_veh_per_s =
      z.congested_bins > 0 ? drop_sum / static_cast<double>(z.congested_bins) : 0.0;
  // The PDE law on the fitted FD (header comment, point 2).
  const double rho_max = fd.rho_max_veh_per_m, gamma = fd.gamma_mps;
  model::DynamicZoneLaw law;
  law.full_density_veh_per_m = 0.5 * rho_max;
  law.congested_speed_limit_mps =
      z.congested_bins > 0 ? std::min(gamma, 4.0 * z.dropped_discharge_veh_per_s / rho_max) : gamma;
  auto metered = [&](double onset) {
    law.onset_density_veh_per_m = onset;
    return model::ComputeDynamicZoneCapacity(law, gamma, rho_max).metered_capacity_veh_per_s;
  };
  // Onset first (full at rho_max / 2); when even onset 0 carries more than the measured
  // capacity, the drop must start at once: onset 0 and the full density lowered instead.
  // Both metered capacities are monotone in the bisected density.
  auto bisect = [&](double lo, double hi, auto&& capacity_at) {
    for (int it = 0; it < 80; ++it) {
      const double mid = 0.5 * (lo + hi);
      (capacity_at(mid) < z.capacity_veh_per_s ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  };
  const double full = law.full_density_veh_per_m;
  if (metered(0.0) > z.capacity_veh_per_s) {
    law.onset_density_veh_per_m = 0.0;
    law.full_density_veh_per_m = bisect(1e-9 * rho_max, full, [&](double f) {
      law.full_density_veh_per_m = f;
      return model::ComputeDynamicZoneCapacity(law, gamma, rho_max).metered_capacity_veh_per_s;
    });
  } else if (metered(full * (1.0 - 1e-9)) <= z.capacity_veh_per_s) {
    law.onset_density_veh_per_m = full * (1.0 - 1e-9);  // the FD carries less than measured
  } else {
    law.onset_density_veh_per_m = bisect(0.0, full * (1.0 - 1e-9), metered);
  }
  const model::DynamicZoneCapacity cap = model::ComputeDynamicZoneCapacity(law, gamma, rho_max);
  z.onset_density_veh_per_m = law.onset_density_veh_per_m;
  z.full_density_veh_per_m = law.full_density_veh_per_m;
  z.congested_speed_limit_mps = law.congested_speed_limit_mps;
  z.law_metered_capacity_veh_per_s = cap.metered_capacity_veh_per_s;
  z.law_overloaded_discharge_veh_per_s = cap.overloaded_discharge_veh_per_s;
  return z;
}

AvLawFit FitAvLaw(const std::vector<double>& av_speed, const std::vector<double>& spacing) {
  if (av_speed.size() != spacing.size())
    throw std::invalid_argument("FitAvLaw: speeds and spacings differ in size");
  double sw = 0.0, sh = 0.0, sww = 0.0, swh = 0.0, wmin = 1e300, wmax = -1e300;
  std::size_t n = 0;
  for (std::size_t i = 0; i < av_speed.size(); ++i) {
    const double w = av_speed[i], h = spacing[i];
    if (!(std::isfinite(w) && std::isfinite(h))) continue;
    sw += w;
    sh += h;
    sww += w * w;
    swh += w * h;
    wmin = std::min(wmin, w);
    wmax = std::max(wmax, w);
    ++n;
  }
  if (n < 3) throw std::invalid_argument("FitAvLaw: fewer than 3 cells behind probe AVs");
  const double dn = static_cast<double>(n);
  const double var = sww - sw * sw / dn;
  if (!(wmax - wmin > 1e-6) || !(var > 0.0))
    throw std::invalid_argument("FitAvLaw: all probe cells at one AV speed, no slope");
  AvLawFit f;
  f.time_headway_s = (swh - sw * sh / dn) / var;
  f.jam_spacing_m = (sh - f.time_headway_s * sw) / dn;
  f.cells = n;
  f.min_speed_mps = wmin;
  f.max_speed_mps = wmax;
  double sse = 0.0;
  for (std::size_t i = 0; i < av_speed.size(); ++i) {
    if (!(std::isfinite(av_speed[i]) && std::isfinite(spacing[i]))) continue;
    const double e = spacing[i] - (f.jam_spacing_m + f.time_headway_s * av_speed[i]);
    sse += e * e;
  }
  f.rmse_m = std::sqrt(sse / dn);
  return f;
}

WaveStats CountWaves(const CellGrid& speed_map, double x0_m, double x1_m, double speed_limit_mps,
                     const CalibrationOptions& o) {
  WaveStats w;
  const double lo = o.wave_low_fraction * speed_limit_mps;
  const double hi = o.wave_high_fraction * speed_limit_mps;
  const std::size_t nx = speed_map.nx(), nt = speed_map.nt();
  double sum = 0.0;
  for (std::size_t ix = 0; ix < nx; ++ix) {
    const double x = speed_map.x_m[ix];
    if (x < x0_m || x > x1_m) continue;
    bool up = true;  // the road starts free
    int cycles = 0;
    for (std::size_t it = 0; it < nt; ++it) {
      double v = speed_map.speed_mps[it * nx + ix];
      if (!std::isfinite(v)) v = speed_limit_mps;  // an empty cell is free road
      if (up && v < lo) {
        ++cycles;
        up = false;
      } else if (!up && v > hi) {
        up = true;
      }
    }
    sum += cycles;
    w.max_cycles = std::max(w.max_cycles, static_cast<double>(cycles));
    ++w.locations;
  }
  w.cycles_per_location = w.locations > 0 ? sum / static_cast<double>(w.locations) : 0.0;
  return w;
}

void SelectFdCells(const CellGrid& edie, const MicrosimOptions& sim, const CalibrationOptions& o,
                   std::vector<double>* density, std::vector<double>* flow) {
  density->clear();
  flow->clear();
  const std::size_t nx = edie.nx();
  const double dx = nx > 1 ? edie.x_m[1] - edie.x_m[0] : sim.length_m;
  for (std::size_t it = 0; it < edie.nt(); ++it)
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const double x = edie.x_m[ix];
      const bool up = x >= o.skip_entrance_m && x + 0.5 * dx <= sim.zone.start_m - o.zone_margin_m;
      const bool down =
          x - 0.5 * dx >= sim.zone.end_m + o.zone_margin_m && x + 0.5 * dx <= sim.length_m + 1e-9;
      if (!(up || down)) continue;
      const double k = edie.density_veh_per_m[it * nx + ix];
      if (!Occupied(k)) continue;
      density->push_back(k);
      flow->push_back(edie.flow_veh_per_s[it * nx + ix]);
    }
}

void ZoneSeriesFromCells(const CellGrid& edie, const MicrosimOptions& sim,
                         std::vector<double>* discharge, std::vector<double>* zone_speed) {
  const std::size_t nx = edie.nx();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double dx = nx > 1 ? edie.x_m[1] - edie.x_m[0] : sim.length_m;
  std::size_t out = nx;
  for (std::size_t ix = 0; ix < nx; ++ix)
    if (std::fabs(edie.x_m[ix] - (sim.zone.end_m + 0.5 * dx)) < 0.25 * dx) out = ix;
  if (out == nx) throw std::invalid_argument("no Edie cell starts at the zone's downstream end");
  discharge->assign(edie.nt(), nan);
  zone_speed->assign(edie.nt(), nan);
  for (std::size_t it = 0; it < edie.nt(); ++it) {
    double q = 0.0, k = 0.0;
    for (std::size_t ix = 0; ix < nx; ++ix) {
      const double x = edie.x_m[ix];
      if (x < sim.zone.start_m || x > sim.zone.end_m) continue;
      q += edie.flow_veh_per_s[it * nx + ix];
      k += edie.density_veh_per_m[it * nx + ix];
    }
    (*discharge)[it] = edie.flow_veh_per_s[it * nx + out];
    (*zone_speed)[it] = k > 0.0 ? q / k : sim.speed_limit_mps;  // empty zone: free
  }
}

namespace {

// The (av, t) bins of probe cells, keyed, with the cells right behind and right ahead.
struct ProbeBin {
  const AvFrameCell* behind = nullptr;   // xi in [-dxi, 0)
  const AvFrameCell* behind2 = nullptr;  // xi in [-2 dxi, -dxi)
  const AvFrameCell* ahead = nullptr;    // xi in [0, dxi)
};

std::map<std::pair<int, double>, ProbeBin> ProbeBins(const std::vector<AvFrameCell>& cells,
                                                     const MicrosimOptions& sim) {
  const double dxi = sim.output.av_frame_dx_m, R = sim.output.av_frame_range_m;
  std::map<std::pair<int, double>, ProbeBin> bins;
  for (const AvFrameCell& c : cells) {
    if (c.target_mps < 0.0) continue;                        // not a probe AV
    if (c.av_time_s < 0.5 * sim.output.edie_dt_s) continue;  // a fraction of a bin
    // The frame must stay clear of the zone (its own law) and of the ramps.
    if (!(c.av_x_m + R < sim.zone.start_m || c.av_x_m - R > sim.zone.end_m)) continue;
    ProbeBin& b = bins[{c.av, c.t_s}];
    if (std::fabs(c.xi_m + 0.5 * dxi) < 1e-6) b.behind = &c;
    if (std::fabs(c.xi_m + 1.5 * dxi) < 1e-6) b.behind2 = &c;
    if (std::fabs(c.xi_m - 0.5 * dxi) < 1e-6) b.ahead = &c;
  }
  return bins;
}

}  // namespace

void SelectAvLawCells(const std::vector<AvFrameCell>& cells, const MicrosimOptions& sim,
                      const CalibrationOptions& o, std::vector<double>* av_speed,
                      std::vector<double>* spacing) {
  av_speed->clear();
  spacing->clear();
  for (const auto& kv : ProbeBins(cells, sim)) {
    const AvFrameCell* b = kv.second.behind;
    if (b == nullptr || !Occupied(b->density_veh_per_m)) continue;
    const double w = b->av_speed_mps;
    if (!(w > 0.0 && w <= o.max_probe_speed_fraction * sim.speed_limit_mps)) continue;
    const double v = b->flow_veh_per_s / b->density_veh_per_m;
    if (std::fabs(v - w) > o.follow_speed_tolerance_mps) continue;  // not car-following
    // The platoon must fill the cell: the next cell upstream is as dense and as slow (else a
    // short platoon leaves part of the cell empty and the spacing reads long).
    const AvFrameCell* b2 = kv.second.behind2;
    if (b2 == nullptr || !(b2->density_veh_per_m >= 0.9 * b->density_veh_per_m)) continue;
    if (std::fabs(b2->flow_veh_per_s / b2->density_veh_per_m - w) > o.follow_speed_tolerance_mps)
      continue;
    av_speed->push_back(w);
    spacing->push_back(1.0 / b->density_veh_per_m);
  }
}

AlphaFit MeasureAlpha(const std::vector<AvFrameCell>& cells, const MicrosimOptions& sim,
                      const FdFit& fd, const CalibrationOptions& o) {
  std::map<double, std::vector<double>> by_target;
  for (const auto& kv : ProbeBins(cells, sim)) {
    const AvFrameCell* a = kv.second.ahead;
    const AvFrameCell* b = kv.second.behind;
    if (a == nullptr || b == nullptr || !Occupied(b->density_veh_per_m)) continue;
    if (!(b->density_veh_per_m >= o.active_density_ratio * a->density_veh_per_m)) continue;
    const double w = a->av_speed_mps;
    if (!(w >= 0.0 && w < fd.gamma_mps)) continue;
    const double f1 =
        fd.rho_max_veh_per_m * (fd.gamma_mps - w) * (fd.gamma_mps - w) / (4.0 * fd.gamma_mps);
    by_target[a->target_mps].push_back(a->relative_flow_veh_per_s / f1);
  }
  AlphaFit f;
  double all = 0.0;
  for (const auto& [target, v] : by_target) {
    double m = 0.0, s = 0.0;
    for (double x : v) m += x;
    m /= static_cast<double>(v.size());
    for (double x : v) s += (x - m) * (x - m);
    f.probe_speed_mps.push_back(target);
    f.alpha.push_back(m);
    f.alpha_std.push_back(v.size() > 1 ? std::sqrt(s / static_cast<double>(v.size() - 1)) : 0.0);
    f.bins.push_back(v.size());
    all += m * static_cast<double>(v.size());
    f.total_bins += v.size();
  }
  f.alpha_mean = f.total_bins > 0 ? all / static_cast<double>(f.total_bins) : 0.0;
  return f;
}

}  // namespace vsl::microsim
