#include "src/microsim/vehicle_controller.h"

#include <algorithm>
#include <cmath>

#include "src/util/input_error.h"

namespace vsl::microsim {
namespace {

[[noreturn]] void Fail(const std::string& prefix, const char* key, double v,
                       const std::string& rule) {
  throw InputError(prefix + "." + key + " = " + FormatValue(v) + ": " + rule);
}

}  // namespace

void VehicleControllerOptions::Validate(const std::string& prefix) const {
  for (std::size_t k = 0; k < 3; ++k) {
    const double g = standstill_gaps_m[k];
    if (!(std::isfinite(g) && g >= 0.0 && (k == 0 || g > standstill_gaps_m[k - 1])))
      Fail(prefix, "standstill_gaps_m", g, "must be >= 0 and strictly increasing (dx0_1 < dx0_2 < dx0_3)");
    const double d = band_decels_mps2[k];
    if (!(std::isfinite(d) && d > 0.0)) Fail(prefix, "band_decels_mps2", d, "must be > 0");
    const double f = band_time_gap_factors[k];
    if (!(std::isfinite(f) && f >= 0.0 && (k == 0 || f >= band_time_gap_factors[k - 1])))
      Fail(prefix, "band_time_gap_factors", f, "must be >= 0 and non-decreasing");
  }
  // Bands must stay ordered for every dv: dx_k grows with k when d_k does not.
  for (std::size_t k = 1; k < 3; ++k)
    if (band_decels_mps2[k] > band_decels_mps2[k - 1])
      Fail(prefix, "band_decels_mps2", band_decels_mps2[k],
           "must be non-increasing (d_1 >= d_2 >= d_3), or the bands cross when closing in");
  if (!(std::isfinite(catch_up_speed_mps) && catch_up_speed_mps >= 0.0 &&
        catch_up_speed_mps <= 30.0))
    Fail(prefix, "catch_up_speed_mps", catch_up_speed_mps, "must be in [0, 30]");
  if (!(std::isfinite(catch_up_band_m) && catch_up_band_m > 0.0))
    Fail(prefix, "catch_up_band_m", catch_up_band_m, "must be > 0");
}

bool ParseAvControlMode(const std::string& name, AvControlMode* mode) {
  if (name == "cap") {
    *mode = AvControlMode::kCap;
    return true;
  }
  if (name == "follower_stopper") {
    *mode = AvControlMode::kFollowerStopper;
    return true;
  }
  return false;
}

const char* AvControlModeName(AvControlMode mode) {
  return mode == AvControlMode::kCap ? "cap" : "follower_stopper";
}

std::array<double, 3> FollowerStopperBands(const VehicleControllerOptions& o,
                                           const ControllerInput& in) {
  const double v = std::max(0.0, in.speed_mps), vl = std::max(0.0, in.leader_speed_mps);
  const double dv = std::min(vl - v, 0.0);  // dv_-
  std::array<double, 3> dx{};
  for (std::size_t k = 0; k < 3; ++k)
    dx[k] = o.standstill_gaps_m[k] + o.band_time_gap_factors[k] * in.time_gap_s * vl +
            dv * dv / (2.0 * o.band_decels_mps2[k]);
  return dx;
}

double FollowerStopperDesiredSpeed(const VehicleControllerOptions& o, const ControllerInput& in) {
  const double limit = std::max(0.0, in.speed_limit_mps);
  double u = std::min(std::max(0.0, in.target_mps), limit);
  if (o.catch_up_speed_mps > 0.0 && std::isfinite(in.gap_m)) {
    const double dx3 = FollowerStopperBands(o, in)[2];
    const double s = std::clamp((in.gap_m - dx3) / o.catch_up_band_m, 0.0, 1.0);
    u += o.catch_up_speed_mps * s;
  }
  return std::min(u, limit);
}

double FollowerStopperCommand(const VehicleControllerOptions& o, const ControllerInput& in) {
  const double u = FollowerStopperDesiredSpeed(o, in);
  if (!std::isfinite(in.gap_m)) return u;  // free road
  const std::array<double, 3> dx = FollowerStopperBands(o, in);
  const double vp = std::min(std::max(in.leader_speed_mps, 0.0), u);  // v' of eq. (3)
  const double g = in.gap_m;
  if (g <= dx[0]) return 0.0;
  if (g <= dx[1]) return vp * (g - dx[0]) / (dx[1] - dx[0]);
  if (g <= dx[2]) return vp + (u - vp) * (g - dx[1]) / (dx[2] - dx[1]);
  return u;
}

double NextSpeed(const VehicleControllerOptions& o, const ControllerInput& in, double accel_mps2,
                 double decel_mps2, double dt_s) {
  const double v = std::max(0.0, in.speed_mps);
  const double cmd = FollowerStopperCommand(o, in);
  return std::clamp(cmd, std::max(0.0, v - decel_mps2 * dt_s), v + accel_mps2 * dt_s);
}

double LeaderLookahead(const VehicleControllerOptions& o, double speed_limit_mps,
                       double time_gap_s) {
  // Largest dx_3 at this limit: the time-gap term at v_l = limit or the kinematic one at
  // v_l = 0, whichever is larger (dx_3 is convex in v_l).
  ControllerInput in;
  in.speed_mps = speed_limit_mps;
  in.time_gap_s = time_gap_s;
  in.leader_speed_mps = 0.0;
  const double stopped = FollowerStopperBands(o, in)[2];
  in.leader_speed_mps = speed_limit_mps;
  const double moving = FollowerStopperBands(o, in)[2];
  return std::max(stopped, moving) + o.catch_up_band_m;
}

}  // namespace vsl::microsim
