// The moving meter and the gain bound; equations in controllability.h.
#include "src/design/controllability.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/model/flux.h"
#include "src/util/input_error.h"

namespace vsl::design {
namespace {

[[noreturn]] void Bad(const char* field, double value, const char* rule) {
  std::ostringstream os;
  os << "controllability: " << field << " must be " << rule << ", got " << value;
  throw InputError(os.str());
}

// beta = (1 - sqrt(1 - alpha))^2 of step 1.
double Beta(double alpha) {
  const double s = std::sqrt(1.0 - alpha);
  return (1.0 - s) * (1.0 - s);
}

}  // namespace

double MeterFlow(const GreenshieldsFd& fd, double alpha, double w) {
  const double g = fd.gamma_mps;
  w = std::clamp(w, 0.0, g);
  return fd.rho_max_veh_per_m / (4.0 * g) * (g - w) * (alpha * g + Beta(alpha) * w);
}

std::optional<double> MeterSpeed(const GreenshieldsFd& fd, double alpha, double q) {
  const double g = fd.gamma_mps;
  if (q <= 0.0) return g;
  const double qn = q * 4.0 * g / fd.rho_max_veh_per_m;  // (g - w)(alpha g + beta w) = qn
  const double c = alpha * g * g - qn;                   // >= 0 iff q <= alpha Q_max
  if (c < 0.0) return std::nullopt;
  const double beta = Beta(alpha);
  const double b = (alpha - beta) * g;  // > 0
  // beta w^2 + b w - c = 0; the cancellation-free form of the positive root.
  const double w = 2.0 * c / (b + std::sqrt(b * b + 4.0 * beta * c));
  return std::min(w, g);
}

double MeterLaw::AlphaAt(const GreenshieldsFd& fd, double w) const {
  if (!car_following) return alpha;
  return model::CarFollowingAlpha(fd.gamma_mps, fd.rho_max_veh_per_m, jam_spacing_m, time_headway_s,
                                  std::clamp(w, 0.0, fd.gamma_mps));
}

double MeterFlow(const GreenshieldsFd& fd, const MeterLaw& law, double w) {
  return MeterFlow(fd, law.AlphaAt(fd, w), w);
}

namespace {
// The tangent state's flux rho_max (gamma^2 - w^2) / (4 gamma) (alpha = 1 in step 1).
double TangentFlow(const GreenshieldsFd& fd, double w) {
  const double g = fd.gamma_mps;
  return fd.rho_max_veh_per_m * (g - w) * (g + w) / (4.0 * g);
}
// w* of the car-following law: q_cf(w) = TangentFlow(w) (q_cf - tangent increases from < 0
// at w = 0 to > 0 at gamma), by bisection to round-off.
double CarFollowingPeakSpeed(const GreenshieldsFd& fd, const MeterLaw& law) {
  double lo = 0.0, hi = fd.gamma_mps;
  for (int it = 0; it < 200 && hi - lo > 1e-12 * fd.gamma_mps; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double q = model::CarFollowingFlow(law.jam_spacing_m, law.time_headway_s, mid);
    (q < TangentFlow(fd, mid) ? lo : hi) = mid;
  }
  return lo;
}
}  // namespace

MeterPeak MeterCeiling(const GreenshieldsFd& fd, const MeterLaw& law, double w_min) {
  MeterPeak p;
  p.speed_mps = law.car_following ? std::max(w_min, CarFollowingPeakSpeed(fd, law)) : w_min;
  p.flow_veh_per_s = MeterFlow(fd, law, p.speed_mps);
  return p;
}

std::optional<double> MeterSpeed(const GreenshieldsFd& fd, const MeterLaw& law, double q) {
  if (!law.car_following) return MeterSpeed(fd, law.alpha, q);
  if (q <= 0.0) return 0.0;
  if (!(q * law.time_headway_s < 1.0)) return std::nullopt;
  const double w = q * law.jam_spacing_m / (1.0 - q * law.time_headway_s);
  if (!(w <= CarFollowingPeakSpeed(fd, law))) return std::nullopt;
  return w;
}

double FreeDensityAtFlow(const GreenshieldsFd& fd, double q) {
  const double rm = fd.rho_max_veh_per_m;
  if (q <= 0.0) return 0.0;
  const double qmax = 0.25 * fd.gamma_mps * rm;
  if (q >= qmax) return 0.5 * rm;
  // gamma rho (1 - rho / rho_max) = q, smaller root, cancellation-free.
  const double disc = std::sqrt(1.0 - q / qmax);
  return 2.0 * q / (fd.gamma_mps * (1.0 + disc));
}

namespace {
// The checks of the site parameters (SiteGainBound); the demand's follow in
// AnalyzeControllability.
void CheckSite(const ControllabilityInput& in) {
  in.road.Validate("road");
  const bool cf = in.law.car_following;
  if (!cf && !(in.law.alpha > 0.0 && in.law.alpha < 1.0)) Bad("alpha", in.law.alpha, "in (0, 1)");
  if (cf && !(std::isfinite(in.law.jam_spacing_m) && in.law.jam_spacing_m > 0.0))
    Bad("jam_spacing_m", in.law.jam_spacing_m, "finite and > 0");
  if (cf && !(std::isfinite(in.law.time_headway_s) && in.law.time_headway_s > 0.0))
    Bad("time_headway_s", in.law.time_headway_s, "finite and > 0");
  const double qc = in.metered_capacity_veh_per_s, qd = in.dropped_discharge_veh_per_s;
  if (!(std::isfinite(qc) && qc > 0.0)) Bad("metered_capacity_veh_per_s", qc, "finite and > 0");
  if (!(std::isfinite(qd) && qd > 0.0 && qd <= qc))
    Bad("dropped_discharge_veh_per_s", qd, "finite, > 0 and <= the metered capacity");
  if (!(std::isfinite(in.min_speed_mps) && in.min_speed_mps >= 0.0 &&
        in.min_speed_mps < in.road.gamma_mps))
    Bad("min_speed_mps", in.min_speed_mps, "in [0, gamma)");
  if (!(in.margin >= 0.0 && in.margin < 1.0)) Bad("margin", in.margin, "in [0, 1)");
  if (!(in.through_share > 0.0 && in.through_share <= 1.0))
    Bad("through_share", in.through_share, "in (0, 1]");
  if (!(std::isfinite(in.joining_veh_per_s) && in.joining_veh_per_s >= 0.0 &&
        in.joining_veh_per_s < qd))
    Bad("joining_veh_per_s", in.joining_veh_per_s, ">= 0 and below the dropped discharge");
}
}  // namespace

SiteBound SiteGainBound(const ControllabilityInput& in) {
  CheckSite(in);
  // Step 4 (in.AtBottleneck): s = 1, j = 0 is the identity, exactly.
  SiteBound b;
  b.peak_above_min = MeterCeiling(in.road, in.law, in.min_speed_mps);
  // What the meter can make the bottleneck carry: at w_min (alpha law) or at the peak.
  b.at_min_veh_per_s = in.AtBottleneck(b.peak_above_min.flow_veh_per_s);
  b.best_meter_flow_veh_per_s =
      std::min((1.0 - in.margin) * in.metered_capacity_veh_per_s, b.at_min_veh_per_s);
  b.rate_gain_veh_per_s = b.best_meter_flow_veh_per_s - in.dropped_discharge_veh_per_s;
  b.rate_gain_pct = 100.0 * b.rate_gain_veh_per_s / in.dropped_discharge_veh_per_s;
  b.platoon_locks = in.platoon_locks;
  return b;
}

ControllabilityReport AnalyzeControllability(const ControllabilityInput& in) {
  const SiteBound site = SiteGainBound(in);
  if (!(std::isfinite(in.duration_s) && in.duration_s > 0.0))
    Bad("duration_s", in.duration_s, "finite and > 0");
  if (!(std::isfinite(in.dt_s) && in.dt_s > 0.0)) Bad("dt_s", in.dt_s, "finite and > 0");
  if (!in.demand) throw InputError("controllability: no demand profile");
  const bool cf = in.law.car_following;
  const double qc = in.metered_capacity_veh_per_s, qd = in.dropped_discharge_veh_per_s;

  const MeterLaw& law = in.law;
  ControllabilityReport r;
  r.road_capacity_veh_per_s = 0.25 * in.road.gamma_mps * in.road.rho_max_veh_per_m;
  const MeterPeak ceiling = MeterCeiling(in.road, law, 0.0);
  r.meter_ceiling_veh_per_s = ceiling.flow_veh_per_s;
  r.meter_ceiling_speed_mps = ceiling.speed_mps;
  r.metered_capacity_veh_per_s = qc;
  r.dropped_discharge_veh_per_s = qd;
  r.capacity_drop_fraction = 1.0 - qd / qc;
  r.meter_target_veh_per_s = (1.0 - in.margin) * qc;
  const MeterPeak& peak_above_min = site.peak_above_min;
  const double at_min = site.at_min_veh_per_s;
  r.best_meter_flow_veh_per_s = site.best_meter_flow_veh_per_s;
  r.best_metered_flow_veh_per_s = in.MeterFlowFor(r.best_meter_flow_veh_per_s);
  if (!cf) {
    r.best_meter_speed_mps = *MeterSpeed(in.road, law, r.best_metered_flow_veh_per_s);
  } else {
    // At the peak itself the inverse may round past w*; below w_min the peak is w_min's.
    r.best_meter_speed_mps = std::max(
        in.min_speed_mps,
        MeterSpeed(in.road, law, r.best_metered_flow_veh_per_s).value_or(peak_above_min.speed_mps));
  }
  const std::optional<double> w_target =
      MeterSpeed(in.road, law, in.MeterFlowFor(r.meter_target_veh_per_s));
  const std::optional<double> w_drop = MeterSpeed(in.road, law, in.MeterFlowFor(qd));
  if (!cf) {
    // q_meter is decreasing: (q_drop, target] <-> [w(target), w(q_drop)), floored at w_min.
    r.useful_speed_lo_mps = std::max(in.min_speed_mps, w_target.value_or(0.0));
    r.useful_speed_hi_mps = w_drop.value_or(-1.0);
  } else {
    // Increasing up to w*: (q_drop, target] <-> (w(q_drop), w(target)], floored at w_min.
    r.useful_speed_lo_mps = std::max(in.min_speed_mps, w_drop.value_or(ceiling.speed_mps));
    r.useful_speed_hi_mps = w_target.value_or(ceiling.speed_mps);
    if (!w_drop) r.useful_speed_hi_mps = -1.0;  // the peak does not reach q_drop
  }
  r.rate_gain_bound_veh_per_s = std::max(0.0, site.rate_gain_veh_per_s);
  r.rate_gain_bound_pct = 100.0 * r.rate_gain_bound_veh_per_s / qd;
  for (double w : in.table_speeds_mps) {
    r.table_speeds_mps.push_back(w);
    r.table_meter_flow_veh_per_s.push_back(MeterFlow(in.road, law, w));
  }

  // Step 3: point-queue model of the zone, without control and with the ideal meter.
  const double qb = r.best_meter_flow_veh_per_s;
  double q_none = 0.0, q_meter = 0.0, served_none = 0.0, served_meter = 0.0;
  bool broken = false;
  const double dt = in.dt_s;
  for (double t = 0.0; t < in.duration_s; t += dt) {
    const double h = std::min(dt, in.duration_s - t);
    const double d = std::max(0.0, in.demand(t + 0.5 * h));
    r.peak_demand_veh_per_s = std::max(r.peak_demand_veh_per_s, d);
    r.excess_volume_veh += std::max(0.0, d - qc) * h;
    const double arrive = d * h;
    // No control: free at q_cap until overloaded, then q_drop until the queue is gone.
    if (!broken && q_none + arrive > qc * h) broken = true;
    const double s_none = std::min(q_none + arrive, (broken ? qd : qc) * h);
    q_none += arrive - s_none;
    served_none += s_none;
    if (broken && q_none <= 1e-12) {
      broken = false;
      q_none = 0.0;
    }
    // Ideal meter: off while the zone can take everything, at q_best when it cannot.
    const double s_meter =
        q_meter <= 1e-12 && arrive <= qc * h ? arrive : std::min(q_meter + arrive, qb * h);
    q_meter += arrive - s_meter;
    served_meter += s_meter;
  }
  r.none_served_veh = served_none;
  r.meter_served_veh = served_meter;
  r.throughput_gain_bound_pct =
      served_none > 0.0 ? 100.0 * (served_meter - served_none) / served_none : 0.0;

  std::ostringstream why;
  const bool moved = in.through_share != 1.0 || in.joining_veh_per_s != 0.0;
  // " veh/s", or " veh/s (<q at the bottleneck> at the bottleneck)" with step 4.
  auto flow = [&](double q_meter) {
    std::ostringstream f;
    f << q_meter << " veh/s";
    if (moved) f << " (" << in.AtBottleneck(q_meter) << " at the bottleneck)";
    return f.str();
  };
  if (in.AtBottleneck(r.meter_ceiling_veh_per_s) <= qd) {
    why << "the meter ceiling " << (cf ? "max_w q_meter(w)" : "alpha*Q_max") << " = "
        << flow(r.meter_ceiling_veh_per_s) << " does not exceed the dropped discharge " << qd
        << " veh/s: no AV speed lets through more than the broken-down zone serves";
  } else if (at_min <= qd) {
    if (cf)
      why << "an AV at any allowed speed (" << in.min_speed_mps << " m/s or more) meters at most ";
    else
      why << "an AV at the slowest allowed speed " << in.min_speed_mps << " m/s meters ";
    why << flow(peak_above_min.flow_veh_per_s) << " <= the dropped discharge " << qd << " veh/s";
  } else if (r.meter_target_veh_per_s <= qd) {
    why << "the meter target (1 - margin) q_cap = " << r.meter_target_veh_per_s
        << " veh/s does not exceed the dropped discharge " << qd << " veh/s";
  } else if (r.excess_volume_veh <= 0.0) {
    why << "the demand (peak " << r.peak_demand_veh_per_s
        << " veh/s) never exceeds the metered capacity " << qc
        << " veh/s: there is no breakdown to prevent";
  } else if (r.throughput_gain_bound_pct <= 0.0) {
    why << "the ideal meter serves no more vehicles than the broken-down zone on this demand";
  }
  r.reason = why.str();
  r.controllable = r.reason.empty();
  return r;
}

}  // namespace vsl::design
