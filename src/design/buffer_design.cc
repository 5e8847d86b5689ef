#include "src/design/buffer_design.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "src/design/controllability.h"
#include "src/design/profile.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

[[noreturn]] void Bad(const std::string& prefix, const char* field, double value,
                      const char* rule) {
  FailOption(prefix, field, value, rule);
}

// Linear interpolation of y on the grid, constant extrapolation (as SpeedProfile).
double Interp(const double* x, const double* y, std::size_t n, double xq) {
  if (xq <= x[0]) return y[0];
  if (xq >= x[n - 1]) return y[n - 1];
  const std::size_t k = static_cast<std::size_t>(std::upper_bound(x, x + n, xq) - x) - 1;
  const double t = (xq - x[k]) / (x[k + 1] - x[k]);
  return y[k] + t * (y[k + 1] - y[k]);
}

// Index of the last grid point strictly below xq, or -1 when none.
std::ptrdiff_t LastBelow(const double* x, std::size_t n, double xq) {
  return static_cast<std::ptrdiff_t>(std::lower_bound(x, x + n, xq) - x) - 1;
}

// Root of a continuous f on [a, b] with f(a) < 0 <= f(b): bisection to tol (the bracket
// comes from the exact scan; f is a quadratic on it, so this cannot fail). Returns the
// end of the final bracket where f >= 0.
template <typename F>
double Bisect(F f, double a, double b, double tol) {
  for (int it = 0; it < 200 && b - a > tol; ++it) {
    const double m = 0.5 * (a + b);
    if (f(m) < 0.0) {
      a = m;
    } else {
      b = m;
    }
  }
  return b;  // the f >= 0 side of the final bracket
}

}  // namespace

void DesignOptions::Validate(const std::string& prefix) const {
  fd.Validate("fd");  // the [fd] table of the density estimate
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(queue_density_veh_per_m) || !(queue_density_veh_per_m < fd.rho_max_veh_per_m))
    Bad(prefix, "queue_density_veh_per_m", queue_density_veh_per_m,
        "finite, > 0 and < fd.rho_max_veh_per_m");
  if (!pos(decel_mps2)) Bad(prefix, "decel_mps2", decel_mps2, "finite and > 0");
  if (!pos(max_buffer_length_m))
    Bad(prefix, "max_buffer_length_m", max_buffer_length_m, "finite and > 0");
  if (!(std::isfinite(min_target_speed_mps) && min_target_speed_mps >= 0.0 &&
        min_target_speed_mps < fd.gamma_mps))
    Bad(prefix, "min_target_speed_mps", min_target_speed_mps, "finite, >= 0 and < fd.gamma_mps");
  if (!pos(solver_tolerance_m))
    Bad(prefix, "solver_tolerance_m", solver_tolerance_m, "finite and > 0");
  if (!(std::isfinite(release_before_m) && release_before_m >= 0.0))
    Bad(prefix, "release_before_m", release_before_m, "finite and >= 0");
  if (!(std::isfinite(switch_on_s) && switch_on_s >= 0.0))
    Bad(prefix, "switch_on_s", switch_on_s, "finite and >= 0");
  if (mode == BufferMode::kPreventive) {
    if (!pos(metered_capacity_veh_per_s))
      Bad(prefix, "metered_capacity_veh_per_s", metered_capacity_veh_per_s,
          "finite and > 0 in preventive mode");
    if (!law.car_following && !(std::isfinite(law.alpha) && law.alpha > 0.0 && law.alpha < 1.0))
      Bad(prefix, "alpha", law.alpha, "in (0, 1)");
    if (law.car_following && !pos(law.jam_spacing_m))
      Bad(prefix, "jam_spacing_m", law.jam_spacing_m, "finite and > 0");
    if (law.car_following && !pos(law.time_headway_s))
      Bad(prefix, "time_headway_s", law.time_headway_s, "finite and > 0");
    if (!(std::isfinite(release_margin) && release_margin >= 0.0 && release_margin < 1.0))
      Bad(prefix, "release_margin", release_margin, "in [0, 1)");
    if (!(std::isfinite(min_excess_veh) && min_excess_veh >= 0.0))
      Bad(prefix, "min_excess_veh", min_excess_veh, "finite and >= 0");
    if (!(std::isfinite(hold_time_s) && hold_time_s >= 0.0))
      Bad(prefix, "hold_time_s", hold_time_s, "finite and >= 0");
    if (!pos(lookahead_m)) Bad(prefix, "lookahead_m", lookahead_m, "finite and > 0");
  }
  auto gap_ok = [](int g) { return g >= 0 && g <= 2; };
  if (!gap_ok(gap_in_buffer)) Bad(prefix, "gap_in_buffer", gap_in_buffer, "0, 1 or 2");
  if (!gap_ok(gap_in_deceleration))
    Bad(prefix, "gap_in_deceleration", gap_in_deceleration, "0, 1 or 2");
  if (!gap_ok(gap_elsewhere)) Bad(prefix, "gap_elsewhere", gap_elsewhere, "0, 1 or 2");
}

const char* BufferModeName(BufferMode m) {
  return m == BufferMode::kPreventive ? "preventive" : "paper";
}

const char* DesignStatusName(DesignStatus s) {
  switch (s) {
    case DesignStatus::kNoBottleneck:
      return "no_bottleneck";
    case DesignStatus::kOutsideGrid:
      return "outside_grid";
    case DesignStatus::kNoQueue:
      return "no_queue";
    case DesignStatus::kRhoBAboveQueue:
      return "rho_b_above_queue";
    case DesignStatus::kConverged:
      return "converged";
    case DesignStatus::kClampedToMax:
      return "clamped_to_max";
    case DesignStatus::kNoExcess:
      return "no_excess";
    case DesignStatus::kOff:
      return "off";
    case DesignStatus::kGuardClosed:
      return "guard_closed";
  }
  return "unknown";
}

const char* DecelStatusName(DecelStatus s) {
  switch (s) {
    case DecelStatus::kNone:
      return "none";
    case DecelStatus::kNotNeeded:
      return "not_needed";
    case DecelStatus::kConverged:
      return "converged";
    case DecelStatus::kReachesGridStart:
      return "reaches_grid_start";
  }
  return "unknown";
}

double QueueStart(const double* x, const double* rho, std::size_t n, double x_bn,
                  double threshold) {
  double prev_x = x_bn;
  double prev_r = Interp(x, rho, n, x_bn);
  if (!(prev_r > threshold)) return x_bn;
  for (std::ptrdiff_t i = LastBelow(x, n, x_bn); i >= 0; --i) {
    const double r = rho[i];
    if (!(r > threshold)) {
      // Crossing of the threshold on the linear piece [x_i, prev_x].
      const double t = (prev_r - threshold) / (prev_r - r);
      return prev_x - t * (prev_x - x[i]);
    }
    prev_x = x[i];
    prev_r = r;
  }
  return x[0];  // queue reaches the start of the data
}

double QueueMass(const double* x, const double* rho, std::size_t n, double x_bn, double l) {
  const double a = x_bn - l;
  double mass = 0.0;
  double hi_x = x_bn;
  double hi_r = Interp(x, rho, n, x_bn);
  for (std::ptrdiff_t i = LastBelow(x, n, x_bn); i >= 0 && x[i] > a; --i) {
    mass += 0.5 * (hi_r + rho[i]) * (hi_x - x[i]);
    hi_x = x[i];
    hi_r = rho[i];
  }
  mass += 0.5 * (hi_r + Interp(x, rho, n, a)) * (hi_x - a);
  return mass;
}

double ExcessMass(const double* x, const double* rho, std::size_t n, double x_bn, double l,
                  double rho_m) {
  // int of max(0, r - rho_m) over one linear piece from (xa, ra) to (xb, rb).
  auto piece = [rho_m](double xa, double ra, double xb, double rb) {
    const double a = ra - rho_m, b = rb - rho_m, w = xb - xa;
    if (a >= 0.0 && b >= 0.0) return 0.5 * (a + b) * w;
    if (a <= 0.0 && b <= 0.0) return 0.0;
    const double pos = std::max(a, b);  // the piece crosses rho_m: a triangle
    return 0.5 * pos * w * pos / (std::fabs(a) + std::fabs(b));
  };
  const double a = x_bn - l;
  double e = 0.0;
  double hi_x = x_bn;
  double hi_r = Interp(x, rho, n, x_bn);
  for (std::ptrdiff_t i = LastBelow(x, n, x_bn); i >= 0 && x[i] > a; --i) {
    e += piece(x[i], rho[i], hi_x, hi_r);
    hi_x = x[i];
    hi_r = rho[i];
  }
  e += piece(a, Interp(x, rho, n, a), hi_x, hi_r);
  return e;
}

BufferLength SolveBufferLength(const double* x, const double* rho, std::size_t n, double x_bn,
                               double rho_b, double l_max, double tol_m) {
  // eq. l_b as a root of g(l) = rho_b l - M(l); see the header for the branch taken.
  BufferLength out;
  const double limit = std::min(l_max, x_bn - x[0]);
  double prev_l = 0.0, prev_g = 0.0;
  double prev_r = Interp(x, rho, n, x_bn);
  if (!(prev_r > rho_b)) {  // g'(0+) = rho_b - rho(x_bn) >= 0: only the trivial root
    out.status = DesignStatus::kRhoBAboveQueue;
    return out;
  }
  if (!(limit > 0.0)) {
    out.status = DesignStatus::kClampedToMax;
    return out;
  }
  std::ptrdiff_t i = LastBelow(x, n, x_bn);
  while (true) {
    // Next breakpoint upstream: a grid point, or the limit.
    double l, r;
    const bool at_limit = i < 0 || x_bn - x[i] >= limit;
    if (at_limit) {
      l = limit;
      r = Interp(x, rho, n, x_bn - limit);
    } else {
      l = x_bn - x[i];
      r = rho[i];
    }
    const double d = l - prev_l;
    const double g = prev_g + rho_b * d - 0.5 * (prev_r + r) * d;  // exact on the piece
    if (g >= 0.0) {
      // g(prev_l + s) = prev_g + (rho_b - prev_r) s - slope s^2 / 2 on [0, d].
      const double slope = d > 0.0 ? (r - prev_r) / d : 0.0;
      const double g0 = prev_g, r0 = prev_r;
      auto gs = [&](double s) { return g0 + (rho_b - r0) * s - 0.5 * slope * s * s; };
      out.status = DesignStatus::kConverged;
      out.length_m = prev_l + Bisect(gs, 0.0, d, tol_m);
      return out;
    }
    if (at_limit) {
      out.status = DesignStatus::kClampedToMax;
      out.length_m = limit;
      return out;
    }
    prev_l = l;
    prev_g = g;
    prev_r = r;
    --i;
  }
}

double RampSpeed(double u_b, double a_d, double x_s, double x) {
  if (x >= x_s) return u_b;
  return std::sqrt(u_b * u_b + 2.0 * a_d * (x_s - x));
}

DecelLength SolveDecelerationLength(const double* x, const double* vbar, std::size_t n, double x_s,
                                    double u_b, double a_d, double tol_m) {
  // Fixed point of the paper's l_d equation == first zero upstream of x_s of
  // d(x) = u(x)^2 - vbar(x)^2 (header, step 4).
  DecelLength out;
  auto dfun = [&](double xx) {
    const double v = Interp(x, vbar, n, xx);
    return u_b * u_b + 2.0 * a_d * (x_s - xx) - v * v;
  };
  if (!(dfun(x_s) < 0.0)) {
    out.status = DecelStatus::kNotNeeded;
    return out;
  }
  double prev_x = x_s;
  for (std::ptrdiff_t i = LastBelow(x, n, x_s); i >= 0; --i) {
    if (dfun(x[i]) >= 0.0) {
      // Bisect in l = x_s - x: d(x_s - l) < 0 at l = x_s - prev_x, >= 0 at x_s - x_i.
      auto f = [&](double l) { return dfun(x_s - l); };
      out.status = DecelStatus::kConverged;
      out.length_m = Bisect(f, x_s - prev_x, x_s - x[i], tol_m);
      return out;
    }
    prev_x = x[i];
  }
  out.status = DecelStatus::kReachesGridStart;
  out.length_m = std::max(0.0, x_s - x[0]);
  return out;
}

DesignSummary DesignTargetSpeed(const DesignOptions& opts, const double* grid_x,
                                const double* smoothed_speed, const double* density, std::size_t n,
                                std::optional<double> x_bn, double rho_b, double* target_speed,
                                int* max_headway) {
  ValidateProfileData(grid_x, smoothed_speed, n, "design grid/smoothed speed");
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(density[i])) {
      std::ostringstream os;
      os << "design density: non-finite value " << density[i] << " at index " << i;
      throw InputError(os.str());
    }
  }
  if (!(std::isfinite(rho_b) && rho_b >= 0.0)) {
    std::ostringstream os;
    os << "design rho_b must be finite and >= 0 (0: no buffer), got " << rho_b;
    throw InputError(os.str());
  }
  if (x_bn && !std::isfinite(*x_bn)) {
    std::ostringstream os;
    os << "design x_bn must be finite, got " << *x_bn;
    throw InputError(os.str());
  }
  std::copy(smoothed_speed, smoothed_speed + n, target_speed);
  std::fill(max_headway, max_headway + n, opts.gap_elsewhere);

  DesignSummary s;
  s.rho_b_veh_per_m = rho_b;
  if (!x_bn) return s;  // kNoBottleneck
  s.x_bn_m = *x_bn;
  if (*x_bn < grid_x[0] || *x_bn > grid_x[n - 1]) {
    s.status = DesignStatus::kOutsideGrid;
    return s;
  }
  if (rho_b == 0.0) {  // "off" (header): the else-branch of the paper's pipeline
    s.status = DesignStatus::kOff;
    return s;
  }
  const double xb = *x_bn;
  // Downstream end of the stretch (release_before_m; xe == xb by default).
  const double xe = std::max(grid_x[0], xb - opts.release_before_m);
  if (opts.mode == BufferMode::kPaper) {
    s.queue_start_m = QueueStart(grid_x, density, n, xb, opts.queue_density_veh_per_m);
    if (!(s.queue_start_m < xb)) {
      s.status = DesignStatus::kNoQueue;
      s.queue_start_m = 0.0;
      return s;
    }
    const BufferLength lb = SolveBufferLength(grid_x, density, n, xb, rho_b,
                                              opts.max_buffer_length_m, opts.solver_tolerance_m);
    s.status = lb.status;
    if (!s.has_buffer()) return s;
    s.buffer_length_m = lb.length_m;
    s.buffer_speed_mps = std::max(opts.fd.Speed(rho_b), opts.min_target_speed_mps);
  } else {
    // P1-P5 of the header.
    const double q_t = (1.0 - opts.release_margin) * opts.metered_capacity_veh_per_s;
    const double rho_m = FreeDensityAtFlow(opts.fd, q_t);
    const double l_max = std::min(opts.max_buffer_length_m, xe - grid_x[0]);
    s.meter_target_veh_per_s = q_t;
    s.excess_veh =
        ExcessMass(grid_x, density, n, xb, std::min(opts.lookahead_m, xb - grid_x[0]), rho_m);
    if (!(s.excess_veh >= opts.min_excess_veh) || !(l_max > 0.0)) {
      s.status = DesignStatus::kNoExcess;
      return s;
    }
    if (!opts.law.car_following) {
      const double w_release = MeterSpeed(opts.fd, opts.law.alpha, q_t).value_or(0.0);
      s.buffer_speed_mps = std::max({opts.fd.Speed(rho_b), w_release, opts.min_target_speed_mps});
      s.meter_flow_veh_per_s = MeterFlow(opts.fd, opts.law.alpha, s.buffer_speed_mps);
    } else {
      const MeterLaw& law = opts.law;
      const double w_release =
          MeterSpeed(opts.fd, law, q_t).value_or(MeterCeiling(opts.fd, law, 0.0).speed_mps);
      s.buffer_speed_mps =
          std::max(std::min(opts.fd.Speed(rho_b), w_release), opts.min_target_speed_mps);
      s.meter_flow_veh_per_s = MeterFlow(opts.fd, law, s.buffer_speed_mps);
    }
    const double rho_s = opts.fd.Density(s.buffer_speed_mps);
    const double storage = rho_s > rho_m ? s.excess_veh / (rho_s - rho_m) : l_max;
    const double want = std::max(storage, s.buffer_speed_mps * opts.hold_time_s);
    s.buffer_length_m = std::min(want, l_max);
    s.status = want < l_max ? DesignStatus::kConverged : DesignStatus::kClampedToMax;
  }
  s.buffer_start_m = xe - s.buffer_length_m;
  const DecelLength ld =
      SolveDecelerationLength(grid_x, smoothed_speed, n, s.buffer_start_m, s.buffer_speed_mps,
                              opts.decel_mps2, opts.solver_tolerance_m);
  s.decel_status = ld.status;
  s.decel_length_m = ld.length_m;
  s.decel_start_m = s.buffer_start_m - ld.length_m;

  // Designed profile (u_b on the buffer, the ramp upstream of it), min with vbar.
  const std::ptrdiff_t lo =
      static_cast<std::ptrdiff_t>(std::lower_bound(grid_x, grid_x + n, s.decel_start_m) - grid_x);
  for (std::size_t i = static_cast<std::size_t>(lo); i < n && grid_x[i] <= xe; ++i) {
    const double xi = grid_x[i];
    if (xi >= s.buffer_start_m) {
      target_speed[i] = std::min(s.buffer_speed_mps, smoothed_speed[i]);
      max_headway[i] = opts.gap_in_buffer;
    } else {
      target_speed[i] = std::min(
          RampSpeed(s.buffer_speed_mps, opts.decel_mps2, s.buffer_start_m, xi), smoothed_speed[i]);
      max_headway[i] = opts.gap_in_deceleration;
    }
  }
  // Inside the buffer min(u_b, vbar) follows vbar where the smoothed profile itself drops
  // into the queue, which can be steeper than a_d. A backward sweep from x_bn caps every
  // point by what a vehicle decelerating at a_d from the next point downstream reaches:
  // u_i <= sqrt(u_{i+1}^2 + 2 a_d (x_{i+1} - x_i)), so the kinematic deceleration of the
  // whole target upstream of x_bn is bounded by a_d (it only lowers the target). With
  // release_before_m the stretch and the sweep end at x_e = x_bn - release_before_m.
  std::size_t hi = static_cast<std::size_t>(std::upper_bound(grid_x, grid_x + n, xe) - grid_x);
  CapDeceleration(grid_x, hi, opts.decel_mps2, target_speed);
  return s;
}

void CapDeceleration(const double* grid_x, std::size_t hi, double a_d, double* target_speed) {
  if (hi < 2) return;
  // The serial sweep is a chain of square roots through each capped point. Most points keep
  // their value (the cap binds only where the profile drops faster than a_d), so first
  // every cap from the unswept targets, independently (the square roots overlap); the sweep
  // then takes a point's cap from there when the point downstream kept its value (the same
  // input, so the same number) and computes it again from the lowered value otherwise.
  auto cap_at = [&](std::size_t i) {  // sqrt(u_{i+1}^2 + 2 a_d (x_{i+1} - x_i))
    return std::sqrt(target_speed[i + 1] * target_speed[i + 1] +
                     2.0 * a_d * (grid_x[i + 1] - grid_x[i]));
  };
  thread_local std::vector<double> caps;
  caps.resize(hi - 1);
  for (std::size_t i = 0; i + 1 < hi; ++i) caps[i] = cap_at(i);
  bool kept = true;  // u_{i+1} is its unswept value
  for (std::size_t i = hi - 1; i-- > 0;) {
    const double cap = kept ? caps[i] : cap_at(i);
    // std::min(u_i, cap): cap only when cap < u_i.
    kept = !(cap < target_speed[i]);
    if (!kept) target_speed[i] = cap;
  }
}

ControllabilityInput SiteControllability(const DesignOptions& opts, double q_drop_veh_per_s) {
  ControllabilityInput in;
  in.road = opts.fd;
  in.law = opts.law;
  in.metered_capacity_veh_per_s = opts.metered_capacity_veh_per_s;
  in.dropped_discharge_veh_per_s = q_drop_veh_per_s;
  in.min_speed_mps = opts.min_target_speed_mps;
  in.margin = opts.release_margin;
  return in;
}

TargetDesign DesignTargetSpeed(const DesignOptions& opts, const std::vector<double>& grid_x,
                               const std::vector<double>& smoothed_speed,
                               const std::vector<double>& density_on_grid,
                               std::optional<double> x_bn, double rho_b) {
  if (grid_x.size() != smoothed_speed.size() || grid_x.size() != density_on_grid.size()) {
    std::ostringstream os;
    os << "design: grid has " << grid_x.size() << " points, smoothed speed "
       << smoothed_speed.size() << ", density " << density_on_grid.size() << " (sizes must match)";
    throw InputError(os.str());
  }
  TargetDesign out;
  out.target_speed_mps.resize(grid_x.size());
  out.max_headway.resize(grid_x.size());
  out.summary = DesignTargetSpeed(opts, grid_x.data(), smoothed_speed.data(),
                                  density_on_grid.data(), grid_x.size(), x_bn, rho_b,
                                  out.target_speed_mps.data(), out.max_headway.data());
  return out;
}

}  // namespace vsl::design
