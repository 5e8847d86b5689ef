// The moving meter and the gain bound; equations in controllability.h.
#include "src/design/controllability.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/model/input_error.h"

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
  const double c = alpha * g * g - qn;                    // >= 0 iff q <= alpha Q_max
  if (c < 0.0) return std::nullopt;
  const double beta = Beta(alpha);
  const double b = (alpha - beta) * g;  // > 0
  // beta w^2 + b w - c = 0; the cancellation-free form of the positive root.
  const double w = 2.0 * c / (b + std::sqrt(b * b + 4.0 * beta * c));
  return std::min(w, g);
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

ControllabilityReport AnalyzeControllability(const ControllabilityInput& in) {
  in.road.Validate("road");
  if (!(in.alpha > 0.0 && in.alpha < 1.0)) Bad("alpha", in.alpha, "in (0, 1)");
  const double qc = in.metered_capacity_veh_per_s, qd = in.dropped_discharge_veh_per_s;
  if (!(std::isfinite(qc) && qc > 0.0)) Bad("metered_capacity_veh_per_s", qc, "finite and > 0");
  if (!(std::isfinite(qd) && qd > 0.0 && qd <= qc))
    Bad("dropped_discharge_veh_per_s", qd, "finite, > 0 and <= the metered capacity");
  if (!(std::isfinite(in.min_speed_mps) && in.min_speed_mps >= 0.0 &&
        in.min_speed_mps < in.road.gamma_mps))
    Bad("min_speed_mps", in.min_speed_mps, "in [0, gamma)");
  if (!(in.margin >= 0.0 && in.margin < 1.0)) Bad("margin", in.margin, "in [0, 1)");
  if (!(std::isfinite(in.duration_s) && in.duration_s > 0.0))
    Bad("duration_s", in.duration_s, "finite and > 0");
  if (!(std::isfinite(in.dt_s) && in.dt_s > 0.0)) Bad("dt_s", in.dt_s, "finite and > 0");
  if (!in.demand) throw InputError("controllability: no demand profile");

  ControllabilityReport r;
  r.road_capacity_veh_per_s = 0.25 * in.road.gamma_mps * in.road.rho_max_veh_per_m;
  r.meter_ceiling_veh_per_s = MeterFlow(in.road, in.alpha, 0.0);
  r.metered_capacity_veh_per_s = qc;
  r.dropped_discharge_veh_per_s = qd;
  r.capacity_drop_fraction = 1.0 - qd / qc;
  r.meter_target_veh_per_s = (1.0 - in.margin) * qc;
  const double at_min = MeterFlow(in.road, in.alpha, in.min_speed_mps);
  r.best_meter_flow_veh_per_s = std::min(r.meter_target_veh_per_s, at_min);
  r.best_meter_speed_mps = *MeterSpeed(in.road, in.alpha, r.best_meter_flow_veh_per_s);
  // q_meter is decreasing: (q_drop, target] <-> [w(target), w(q_drop)), floored at w_min.
  const std::optional<double> w_target = MeterSpeed(in.road, in.alpha, r.meter_target_veh_per_s);
  const std::optional<double> w_drop = MeterSpeed(in.road, in.alpha, qd);
  r.useful_speed_lo_mps = std::max(in.min_speed_mps, w_target.value_or(0.0));
  r.useful_speed_hi_mps = w_drop.value_or(-1.0);
  r.rate_gain_bound_veh_per_s = std::max(0.0, r.best_meter_flow_veh_per_s - qd);
  r.rate_gain_bound_pct = 100.0 * r.rate_gain_bound_veh_per_s / qd;
  for (double w : in.table_speeds_mps) {
    r.table_speeds_mps.push_back(w);
    r.table_meter_flow_veh_per_s.push_back(MeterFlow(in.road, in.alpha, w));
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
  if (r.meter_ceiling_veh_per_s <= qd) {
    why << "the meter ceiling alpha*Q_max = " << r.meter_ceiling_veh_per_s
        << " veh/s does not exceed the dropped discharge " << qd
        << " veh/s: no AV speed lets through more than the broken-down zone serves";
  } else if (at_min <= qd) {
    why << "an AV at the slowest allowed speed " << in.min_speed_mps << " m/s meters "
        << at_min << " veh/s <= the dropped discharge " << qd << " veh/s";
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
