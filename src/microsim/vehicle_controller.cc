#include "src/microsim/vehicle_controller.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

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
      Fail(prefix, "standstill_gaps_m", g,
           "must be >= 0 and strictly increasing (dx0_1 < dx0_2 < dx0_3)");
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
  if (!release_region_m.empty()) {
    if (release_region_m.size() != 2)
      throw InputError(prefix + ".release_region_m: needs [] or 2 values [start, end) (m), got " +
                       std::to_string(release_region_m.size()));
    if (!(std::isfinite(release_region_m[0]) && release_region_m[0] >= 0.0))
      Fail(prefix, "release_region_m", release_region_m[0], "start must be >= 0");
    if (!(std::isfinite(release_region_m[1]) && release_region_m[1] > release_region_m[0]))
      Fail(prefix, "release_region_m", release_region_m[1],
           "end must be greater than start = " + FormatValue(release_region_m[0]));
  }
  if (mode == AvControlMode::kGapOpener) gap_opener.Validate(prefix + ".gap_opener");
}

bool InReleaseRegion(const VehicleControllerOptions& o, double x_m) {
  return o.release_region_m.size() == 2 && x_m >= o.release_region_m[0] &&
         x_m < o.release_region_m[1];
}

void GapOpenerOptions::Validate(const std::string& prefix) const {
  for (std::size_t k = 0; k < 3; ++k) {
    const double g = standstill_gaps_m[k];
    if (!(std::isfinite(g) && g >= 0.0 && (k == 0 || g > standstill_gaps_m[k - 1])))
      Fail(prefix, "standstill_gaps_m", g,
           "must be >= 0 and strictly increasing (dx0_1 < dx0_2 < dx0_3)");
  }
  if (reference_lookahead_m.empty())
    throw InputError(prefix + ".reference_lookahead_m = []: needs at least one offset");
  for (double d : reference_lookahead_m)
    if (!(std::isfinite(d) && d >= 0.0 && d <= 5000.0))
      Fail(prefix, "reference_lookahead_m", d, "each offset must be in [0, 5000] m");
  auto positive = [&](const char* key, double v) {
    if (!(std::isfinite(v) && v > 0.0)) Fail(prefix, key, v, "must be > 0");
  };
  auto non_negative = [&](const char* key, double v) {
    if (!(std::isfinite(v) && v >= 0.0)) Fail(prefix, key, v, "must be >= 0");
  };
  non_negative("reference_time_constant_s", reference_time_constant_s);
  non_negative("leader_filter_s", leader_filter_s);
  non_negative("blend_low_headway_s", blend_low_headway_s);
  if (!(std::isfinite(blend_high_headway_s) && blend_high_headway_s > blend_low_headway_s))
    Fail(prefix, "blend_high_headway_s", blend_high_headway_s,
         "must be > blend_low_headway_s = " + FormatValue(blend_low_headway_s));
  positive("time_headway_s", time_headway_s);
  if (!(std::isfinite(max_headway_s) && max_headway_s >= time_headway_s))
    Fail(prefix, "max_headway_s", max_headway_s,
         "must be >= time_headway_s = " + FormatValue(time_headway_s));
  non_negative("headway_gain_mps_per_s", headway_gain_mps_per_s);
  if (!(std::isfinite(leader_gain) && leader_gain >= 0.0 && leader_gain <= 1.0))
    Fail(prefix, "leader_gain", leader_gain, "must be in [0, 1]");
  positive("accel_mps2", accel_mps2);
  positive("decel_mps2", decel_mps2);
  positive("safe_time_constant_s", safe_time_constant_s);
  non_negative("safe_min_gap_m", safe_min_gap_m);
  non_negative("safe_min_headway_s", safe_min_headway_s);
  positive("safe_decel_mps2", safe_decel_mps2);
  if (reference == GapOpenerReferenceMode::kBraking)
    positive("reference_decel_mps2", reference_decel_mps2);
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
  if (name == "gap_opener") {
    *mode = AvControlMode::kGapOpener;
    return true;
  }
  return false;
}

const char* AvControlModeName(AvControlMode mode) {
  switch (mode) {
    case AvControlMode::kCap:
      return "cap";
    case AvControlMode::kFollowerStopper:
      return "follower_stopper";
    case AvControlMode::kGapOpener:
      return "gap_opener";
  }
  return "?";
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

double GapOpenerDesiredSpeed(const GapOpenerOptions& o, const ControllerInput& in, double dt_s,
                             GapOpenerState* st) {
  const double v = std::max(0.0, in.speed_mps);
  const double limit = std::max(0.0, in.speed_limit_mps);
  const double ref = std::clamp(in.target_mps, 0.0, limit);
  const bool leader = std::isfinite(in.gap_m);
  const double vl = leader ? std::max(0.0, in.leader_speed_mps) : v;
  if (!st->initialised) {
    st->initialised = true;
    st->desired_mps = v;
    st->leader_filtered_mps = vl;
    st->reference_mps = ref;
  }
  // First-order filters (backward Euler, so a zero time constant passes the input).
  st->reference_mps += dt_s / (o.reference_time_constant_s + dt_s) * (ref - st->reference_mps);
  st->leader_filtered_mps += dt_s / (o.leader_filter_s + dt_s) * (vl - st->leader_filtered_mps);
  const double prev = st->desired_mps;
  double u;
  if (!leader) {
    u = st->reference_mps;
  } else {
    const double h = in.gap_m / std::max(v, 0.1);
    const double w = std::clamp(
        (h - o.blend_low_headway_s) / (o.blend_high_headway_s - o.blend_low_headway_s), 0.0, 1.0);
    const double dh =
        std::clamp(h - o.time_headway_s, -o.time_headway_s, o.max_headway_s - o.time_headway_s);
    u = w * st->reference_mps + (1.0 - w) * prev + o.headway_gain_mps_per_s * dh +
        o.leader_gain * (st->leader_filtered_mps - v);
  }
  u = std::clamp(u, prev - o.decel_mps2 * dt_s, prev + o.accel_mps2 * dt_s);
  if (leader) {
    const double room = in.gap_m - o.safe_min_gap_m;
    const double v_linear = vl + (room - o.safe_min_headway_s * v) / o.safe_time_constant_s;
    const double v_stop = std::sqrt(vl * vl + 2.0 * o.safe_decel_mps2 * std::max(0.0, room)) -
                          o.safe_decel_mps2 * dt_s;
    const double v_safe = std::max(0.0, std::min(v_linear, v_stop));
    u = std::min(u, v_safe);
  }
  u = std::clamp(u, 0.0, limit);
  st->desired_mps = u;
  return u;
}

bool ParseGapOpenerReference(const std::string& name, GapOpenerReferenceMode* mode) {
  if (name == "mean") {
    *mode = GapOpenerReferenceMode::kMean;
    return true;
  }
  if (name == "braking") {
    *mode = GapOpenerReferenceMode::kBraking;
    return true;
  }
  return false;
}

const char* GapOpenerReferenceName(GapOpenerReferenceMode mode) {
  return mode == GapOpenerReferenceMode::kMean ? "mean" : "braking";
}

double GapOpenerReference(const GapOpenerOptions& o, const std::vector<double>& targets_mps) {
  const std::vector<double>& d = o.reference_lookahead_m;
  if (targets_mps.size() != d.size() || d.empty())
    throw std::invalid_argument("GapOpenerReference: one target per look-ahead offset");
  if (o.reference == GapOpenerReferenceMode::kMean) {
    double sum = 0.0;
    for (double t : targets_mps) sum += t;
    return sum / static_cast<double>(d.size());
  }
  double r = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double t = std::max(0.0, targets_mps[i]);
    r = std::min(r, std::sqrt(t * t + 2.0 * o.reference_decel_mps2 * d[i]));
  }
  return r;
}

VehicleControllerOptions GapOpenerLowerLayer(const VehicleControllerOptions& o) {
  VehicleControllerOptions fs = o;
  fs.mode = AvControlMode::kFollowerStopper;
  fs.catch_up_speed_mps = 0.0;
  fs.standstill_gaps_m = o.gap_opener.standstill_gaps_m;
  return fs;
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
