#include "src/microsim/zone_law.h"

#include <algorithm>
#include <cmath>

#include "src/model/dynamic_zone.h"
#include "src/util/input_error.h"

namespace vsl::microsim {

const char* ZoneLawKindName(ZoneLawKind kind) {
  return kind == ZoneLawKind::kIdmEquilibrium ? "idm_equilibrium" : "piecewise_linear";
}

bool ParseZoneLawKind(const std::string& name, ZoneLawKind* kind) {
  if (name == "piecewise_linear") {
    *kind = ZoneLawKind::kPiecewiseLinear;
    return true;
  }
  if (name == "idm_equilibrium") {
    *kind = ZoneLawKind::kIdmEquilibrium;
    return true;
  }
  return false;
}

void ZoneLaw::Validate(const std::string& prefix) const {
  auto fail = [&](const char* key, double v, const std::string& rule) {
    throw InputError(prefix + "." + key + " = " + FormatValue(v) + ": " + rule);
  };
  if (!(std::isfinite(start_m) && start_m > 0.0)) fail("start_m", start_m, "must be > 0");
  if (!(std::isfinite(end_m) && end_m > start_m))
    fail("end_m", end_m, "must be greater than start_m = " + FormatValue(start_m));
  if (!(std::isfinite(speed_limit_mps) && speed_limit_mps > 0.0))
    fail("speed_limit_mps", speed_limit_mps, "must be > 0");
  if (!(std::isfinite(onset_density_veh_per_m) && onset_density_veh_per_m >= 0.0))
    fail("onset_density_veh_per_m", onset_density_veh_per_m, "must be >= 0");
  if (!(std::isfinite(full_density_veh_per_m) && full_density_veh_per_m > onset_density_veh_per_m))
    fail("full_density_veh_per_m", full_density_veh_per_m,
         "must be greater than onset_density_veh_per_m = " + FormatValue(onset_density_veh_per_m));
  if (!(std::isfinite(congested_speed_limit_mps) && congested_speed_limit_mps > 0.0 &&
        congested_speed_limit_mps <= speed_limit_mps))
    fail("congested_speed_limit_mps", congested_speed_limit_mps,
         "must be in (0, speed_limit_mps = " + FormatValue(speed_limit_mps) + "]");
  if (kind == ZoneLawKind::kIdmEquilibrium) {
    if (!(std::isfinite(coefficient) && coefficient > 0.0 && coefficient <= 1.0))
      fail("coefficient", coefficient, "must be in (0, 1]");
    if (!(std::isfinite(forced_decel_mps2) && forced_decel_mps2 > 0.0 && forced_decel_mps2 <= 9.0))
      fail("forced_decel_mps2", forced_decel_mps2, "must be in (0, 9]");
    idm.Validate(prefix + ".idm");
  }
}

double ZoneLaw::SpeedLimit(int vehicles) const { return SpeedLimitAt(Density(vehicles)); }

double ZoneLaw::SpeedLimitAt(double rho_veh_per_m) const {
  if (kind == ZoneLawKind::kIdmEquilibrium) return coefficient * idm.SpeedAt(rho_veh_per_m);
  model::DynamicZoneLaw law;
  law.onset_density_veh_per_m = onset_density_veh_per_m;
  law.full_density_veh_per_m = full_density_veh_per_m;
  law.congested_speed_limit_mps = congested_speed_limit_mps;
  return model::DynamicZoneSpeed(law, speed_limit_mps, rho_veh_per_m);
}

bool ZoneLaw::Congested(double rho_veh_per_m, const ZoneFluxPeak& peak) const {
  if (kind == ZoneLawKind::kIdmEquilibrium) return rho_veh_per_m > peak.density_veh_per_m;
  return SpeedLimitAt(rho_veh_per_m) <= congested_speed_limit_mps;
}

ZoneFluxPeak ZoneLaw::FluxPeak() const {
  const double ceiling = kind == ZoneLawKind::kIdmEquilibrium ? idm.JamDensity() : 1.0;
  constexpr double kStep = 1e-5;
  const int n = static_cast<int>(std::ceil(ceiling / kStep));
  int best = 0;
  double best_q = -1.0;
  for (int i = 0; i <= n; ++i) {
    const double q = Flux(std::min(ceiling, i * kStep));
    if (q > best_q) {
      best_q = q;
      best = i;
    }
  }
  // Golden section on the two cells around the best knot.
  double a = std::max(0.0, (best - 1) * kStep), b = std::min(ceiling, (best + 1) * kStep);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - g * (b - a), d = a + g * (b - a);
  for (int i = 0; i < 100 && b - a > 1e-15; ++i) {
    if (Flux(c) > Flux(d)) {
      b = d;
    } else {
      a = c;
    }
    c = b - g * (b - a);
    d = a + g * (b - a);
  }
  ZoneFluxPeak p;
  const double rho = 0.5 * (a + b);
  if (Flux(rho) >= best_q) {
    p.density_veh_per_m = rho;
    p.flux_veh_per_s = Flux(rho);
  } else {
    p.density_veh_per_m = std::min(ceiling, best * kStep);
    p.flux_veh_per_s = best_q;
  }
  return p;
}

bool ZoneLaw::FreeState(double q, double entry, const ZoneFluxPeak& peak,
                        ZoneFreeState* state) const {
  const double L = length_m(), b = forced_decel_mps2;
  auto tau = [&](double v, double* braking) {
    if (!(entry > v)) {
      *braking = 0.0;
      return L / std::max(v, 1e-12);
    }
    const double d = (entry * entry - v * v) / (2.0 * b);
    if (d >= L) {  // braking through the whole zone: L = entry t - b t^2 / 2
      *braking = L;
      return (entry - std::sqrt(std::max(0.0, entry * entry - 2.0 * b * L))) / b;
    }
    *braking = d;
    return (entry - v) / b + (L - d) / v;
  };
  auto gap = [&](double v) {
    double braking = 0.0;
    return SpeedLimitAt(q * tau(v, &braking) / L) - v;
  };
  // V_BN(n / L) - V is positive for small V at low q; scan down from the top for the
  // last sign change (the largest root), then bisect the scan cell it lies in.
  const double top = SpeedLimitAt(0.0);
  constexpr double kScan = 1e-2;
  double hi = top;
  if (gap(top) < 0.0) {
    double v = top - kScan;
    while (v > kScan && gap(v) < 0.0) v -= kScan;
    if (!(v > kScan)) return false;
    double lo = v;
    hi = v + kScan;
    for (int i = 0; i < 100; ++i) {
      const double mid = 0.5 * (lo + hi);
      if (gap(mid) >= 0.0)
        lo = mid;
      else
        hi = mid;
    }
    hi = lo;
  }
  double braking = 0.0;
  const double time_in_zone = tau(hi, &braking);
  if (q * time_in_zone / L > peak.density_veh_per_m) return false;  // the congested branch
  if (state) {
    state->speed_mps = hi;
    state->time_in_zone_s = time_in_zone;
    state->vehicles = q * time_in_zone;
    state->braking_m = braking;
  }
  return true;
}

double ZoneLaw::FreeCapacity(double entry, const ZoneFluxPeak& peak) const {
  double lo = 0.0, hi = 10.0;  // veh/s per lane: far above any lane's capacity
  for (int i = 0; i < 100 && hi - lo > 1e-9; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (FreeState(mid, entry, peak, nullptr))
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

double ZoneLaw::PlatoonSpeed(double jam_spacing_m, double time_headway_s) const {
  if (!(std::isfinite(jam_spacing_m) && jam_spacing_m > 0.0))
    throw InputError("zone platoon: jam spacing " + FormatValue(jam_spacing_m) + " must be > 0");
  if (!(std::isfinite(time_headway_s) && time_headway_s >= 0.0))
    throw InputError("zone platoon: time headway " + FormatValue(time_headway_s) + " must be >= 0");
  // Monotone (non-increasing) iteration of an increasing map bounded below by the
  // congested limit: converges to the largest fixed point at or below the limit.
  double v = speed_limit_mps;
  for (int k = 0; k < 100000; ++k) {
    const double next = SpeedLimitAt(PlatoonDensity(jam_spacing_m, time_headway_s, v));
    if (!(next < v - 1e-12)) return std::min(v, next);
    v = next;
  }
  return v;
}

bool ZoneLaw::PlatoonLocks(double jam_spacing_m, double time_headway_s) const {
  const double v_p = PlatoonSpeed(jam_spacing_m, time_headway_s);
  if (kind == ZoneLawKind::kIdmEquilibrium)
    return Congested(PlatoonDensity(jam_spacing_m, time_headway_s, v_p), FluxPeak());
  return !(v_p > congested_speed_limit_mps);
}

}  // namespace vsl::microsim
