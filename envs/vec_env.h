// Gymnasium-style vectorized environment contract (envpool's env/spec split).
// Autoreset mode: same-step. When env i finishes an episode in Step(), obs[i] is already the
// first observation of its next episode and final_obs[i] holds the last observation of the
// finished one, so a truncated episode can be bootstrapped from V(final_obs).
// Seeds: Reset(seed) seeds env i with seed + i; later episodes draw from that env's RNG.
// No LibTorch here (DESIGN.md section 2).
#ifndef VSL_ENVS_VEC_ENV_H_
#define VSL_ENVS_VEC_ENV_H_

#include <cstdint>
#include <string>
#include <vector>

namespace vsl::envs {

enum class AutoresetMode { kSameStep };

struct EnvSpec {
  int obs_dim = 0;
  std::vector<double> obs_positions_m;  // offsets from the standing bottleneck (neg. = upstream)
  // The row's layout (issue 27, src/control/observation_memory.h): obs_dim = obs_snapshots *
  // (values per snapshot: the offsets, times 2 with the density channel) + obs_actions.
  int obs_snapshots = 1;
  int obs_actions = 0;
  double action_low = 0.0;  // rho_b bounds, veh/m
  double action_high = 0.0;
  int max_episode_steps = 0;  // truncation limit (control intervals)
  double control_interval_s = 60.0;
  double reward_scale = 1.0;  // reward = throughput_veh_per_h * reward_scale
  AutoresetMode autoreset = AutoresetMode::kSameStep;
};

// Per-env diagnostics of the last control interval.
struct EnvInfo {
  double throughput_veh_per_h = 0.0;  // discharge through the bottleneck probe
  double mean_speed_mps = 0.0;        // space-mean speed over the road
  double speed_std_mps = 0.0;         // std of cell speeds over the road
  double travel_time_veh_h = 0.0;     // total travel time in the interval
  double distance_veh_km = 0.0;       // vehicle-km travelled in the interval
  double queue_veh = 0.0;             // upstream point queue at the end of the interval
  double rho_b = 0.0;                 // the action actually applied (after clipping; 0: "off")
  int episode_step = 0;               // steps taken in the current episode after this one
  bool bottleneck_found = false;
  // Added by envs/traffic_env (additions only; fields above are the trainer's contract).
  double episode_return = 0.0;    // sum of rewards of the current episode incl. this step
  double x_bn_m = 0.0;            // bottleneck location used by the design (0 if none)
  double buffer_length_m = 0.0;   // l_b of the design applied in the interval (0: none)
  double buffer_speed_mps = 0.0;  // u_b of that design (0: no buffer)
  bool guard_open = true;         // the guard let the primary site buffer (issue 26)
};

struct StepResult {
  std::vector<float> obs;           // num_envs * obs_dim, row-major
  std::vector<float> reward;        // num_envs
  std::vector<uint8_t> terminated;  // num_envs; 1 = the MDP ended (no bootstrap)
  std::vector<uint8_t> truncated;   // num_envs; 1 = time limit hit (bootstrap from final_obs)
  std::vector<float> final_obs;     // num_envs * obs_dim, valid where terminated|truncated
  std::vector<EnvInfo> info;        // num_envs
};

class VecEnv {
 public:
  virtual ~VecEnv() = default;
  virtual const EnvSpec& spec() const = 0;
  virtual int num_envs() const = 0;
  virtual void Reset(uint64_t seed, std::vector<float>* obs) = 0;
  // actions: num_envs values of rho_b (veh/m); values outside the bounds are clipped.
  virtual void Step(const std::vector<float>& actions, StepResult* out) = 0;
  // Complete state (roads, RNGs, episode counters) for exact resume.
  virtual std::string SaveState() const = 0;
  virtual void LoadState(const std::string& bytes) = 0;
};

}  // namespace vsl::envs

#endif  // VSL_ENVS_VEC_ENV_H_
