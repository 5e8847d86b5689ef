#include "envs/tse_days.h"

#include <random>

#include "envs/traffic_env.h"

namespace vsl::envs {

std::vector<tse::DaySeries> SimulateEnvDays(const EnvConfig& cfg0, const std::vector<int32_t>& day_ids,
                                            uint64_t seed, int threads,
                                            const Controller* controller) {
  std::vector<tse::DaySeries> out(day_ids.size());
  if (day_ids.empty()) return out;
  EnvConfig cfg = cfg0;
  cfg.observation.predictor = "none";
  cfg.observation.predictor_impl.reset();
  const int n = static_cast<int>(day_ids.size());
  TrafficVecEnv env(cfg, n, threads);
  env.SetAutoreset(false);
  env.SetControlEnabled(true);
  const EnvSpec& spec = env.spec();
  std::mt19937_64 g(seed);
  std::vector<float> constant(n);
  for (float& a : constant) {
    const double u = static_cast<double>(g() >> 11) * 0x1.0p-53;
    a = static_cast<float>(spec.action_low + u * (spec.action_high - spec.action_low));
  }
  std::vector<float> obs, actions = constant;
  env.Reset(seed, &obs);
  auto record = [&] {
    for (int i = 0; i < n; ++i) {
      const std::vector<double>& s = env.measured_segment_speeds(i);
      out[i].speed_mps.insert(out[i].speed_mps.end(), s.begin(), s.end());
    }
  };
  for (int i = 0; i < n; ++i) {
    out[i].day = day_ids[i];
    out[i].time_of_day0_s = cfg.observation.day_start_s;
  }
  record();
  StepResult step;
  for (int k = 0; k < spec.max_episode_steps; ++k) {
    if (controller != nullptr) (*controller)(obs, n, spec.obs_dim, &actions);
    env.Step(actions, &step);
    obs = step.obs;
    record();
  }
  return out;
}

}  // namespace vsl::envs
