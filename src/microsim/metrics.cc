#include "src/microsim/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace vsl::microsim {

std::string FormatMetricsLine(const std::string& controller, const RunMetrics& m) {
  char buf[768];
  std::snprintf(buf, sizeof buf,
                "controller=%s throughput_veh_per_h=%.2f mpg=%.2f fuel_gal=%.2f vmt_mi=%.2f "
                "mean_speed_mph=%.2f speed_std_mph=%.2f throughput_up_veh_per_h=%.2f "
                "throughput_mid_veh_per_h=%.2f throughput_congested_veh_per_h=%.2f "
                "zone_congested_share=%.4f throughput_interval_veh_per_h=%.2f "
                "throughput_up_interval_veh_per_h=%.2f throughput_mid_interval_veh_per_h=%.2f "
                "energy_model=%s insertion_wait_veh_h=%.3f total_time_veh_h=%.3f",
                controller.c_str(), m.throughput_veh_per_h, m.mpg, m.fuel_gal, m.vmt_mi,
                m.mean_speed_mph, m.speed_std_mph, m.throughput_up_veh_per_h,
                m.throughput_mid_veh_per_h, m.throughput_congested_veh_per_h,
                m.zone_congested_share, m.throughput_interval_veh_per_h,
                m.throughput_up_interval_veh_per_h, m.throughput_mid_interval_veh_per_h,
                EnergyModelName(m.energy_model), m.insertion_wait_veh_h, m.total_time_veh_h);
  return buf;
}

void MetricsAccumulator::AddCrossing(Probe probe, double t_s, double dt_s) {
  const std::size_t i = static_cast<std::size_t>(probe);
  first_down_s_[i] = std::min(first_down_s_[i], t_s);
  last_up_s_[i] = std::max(last_up_s_[i], t_s - dt_s);
  switch (probe) {
    case Probe::kUpstream:
      ++crossings_up_;
      break;
    case Probe::kMiddle:
      ++crossings_mid_;
      break;
    case Probe::kDownstream:
      ++crossings_;
      if (t_s >= window_start_ && t_s < window_end_) ++crossings_window_;
      break;
  }
}

void MetricsAccumulator::AddZoneState(double t_s, bool at_congested_limit) {
  if (!(t_s >= window_start_ && t_s < window_end_)) return;
  ++zone_window_steps_;
  if (at_congested_limit) ++zone_congested_steps_;
}

void MetricsAccumulator::AddSample(double speed_mps, double distance_m, double dt_s,
                                   double fuel_mg_per_s, double accel_mps2) {
  ++samples_;
  distance_m_ += distance_m;
  time_s_ += dt_s;
  if (energy_model_ == EnergyModel::kPfm2019Rav4)
    pfm_gal_ += Pfm2019Rav4FuelGramsPerSecond(speed_mps, accel_mps2) *
                kPfmGallonsPerHourPerGramPerSecond / 3600.0 * dt_s;
  else
    fuel_mg_ += fuel_mg_per_s * dt_s;
  const double d = speed_mps - mean_;
  mean_ += d / static_cast<double>(samples_);
  m2_ += d * (speed_mps - mean_);
}

RunMetrics MetricsAccumulator::Finish(double duration_s) const {
  if (!(duration_s > 0.0)) throw std::invalid_argument("metrics: duration must be > 0");
  RunMetrics m;
  m.duration_s = duration_s;
  m.crossings = crossings_;
  m.vehicle_steps = samples_;
  m.throughput_veh_per_h = static_cast<double>(crossings_) * 3600.0 / duration_s;
  m.crossings_up = crossings_up_;
  m.crossings_mid = crossings_mid_;
  m.crossings_congested = crossings_window_;
  m.throughput_up_veh_per_h = static_cast<double>(crossings_up_) * 3600.0 / duration_s;
  m.throughput_mid_veh_per_h = static_cast<double>(crossings_mid_) * 3600.0 / duration_s;
  m.congested_start_s = window_start_;
  m.congested_end_s = std::min(window_end_, duration_s);
  const double w = m.congested_end_s - m.congested_start_s;
  m.throughput_congested_veh_per_h =
      w > 0.0 ? static_cast<double>(crossings_window_) * 3600.0 / w : 0.0;
  m.zone_window_steps = zone_window_steps_;
  m.zone_congested_steps = zone_congested_steps_;
  m.zone_congested_share = zone_window_steps_ > 0 ? static_cast<double>(zone_congested_steps_) /
                                                        static_cast<double>(zone_window_steps_)
                                                  : 0.0;
  m.vmt_mi = distance_m_ / kMetersPerMile;
  // mg -> g -> l -> gal.
  m.energy_model = energy_model_;
  m.fuel_gal = energy_model_ == EnergyModel::kPfm2019Rav4
                   ? pfm_gal_
                   : fuel_mg_ * 1e-3 / kGasolineGramsPerLiter / kLitersPerUsGallon;
  const int64_t counts[3] = {crossings_up_, crossings_mid_, crossings_};
  double* rates[3] = {&m.throughput_up_interval_veh_per_h, &m.throughput_mid_interval_veh_per_h,
                      &m.throughput_interval_veh_per_h};
  for (std::size_t i = 0; i < 3; ++i) {
    const double span = last_up_s_[i] - first_down_s_[i];
    *rates[i] = counts[i] > 1 && span > 0.0 ? static_cast<double>(counts[i]) * 3600.0 / span : 0.0;
  }
  m.mpg = m.fuel_gal > 0.0 ? m.vmt_mi / m.fuel_gal : 0.0;
  m.vht_h = time_s_ / 3600.0;
  m.insertion_wait_veh_h = insertion_wait_s_ / 3600.0;
  m.total_time_veh_h = m.vht_h + m.insertion_wait_veh_h;
  m.mean_speed_mph = time_s_ > 0.0 ? distance_m_ / time_s_ / kMpsPerMph : 0.0;
  m.speed_std_mph =
      samples_ > 1 ? std::sqrt(m2_ / static_cast<double>(samples_)) / kMpsPerMph : 0.0;
  return m;
}

}  // namespace vsl::microsim
