// Mornings of the environment itself as TSE day series (`vsl tse dataset`, [tse.data]
// env_days_fraction): the predictor is deployed on traffic the buffer controller shapes
// (slow AV stretches upstream of the zone, a metered zone), which the uncontrolled mornings
// of src/tse/day_simulator.h never show. These days run TrafficVecEnv (control on, the
// config's draws of demand, timing, severity and initial density; env k seeded seed + k)
// under a Controller (a constant rho_b per day, or a policy) and record the measured
// (undelayed) segment speeds at reset and after every control interval: 1 + max_episode_
// steps frames, control.interval_s apart, from observation.day_start_s.
#ifndef VSL_ENVS_TSE_DAYS_H_
#define VSL_ENVS_TSE_DAYS_H_

#include <cstdint>
#include <vector>

#include "envs/env_config.h"
#include "envs/evaluation.h"
#include "src/tse/dataset.h"

namespace vsl::envs {

// day_ids.size() days; controller == nullptr: a constant rho_b per day, uniform over the
// action bounds (drawn from seed). The config's observation.predictor is not used.
std::vector<tse::DaySeries> SimulateEnvDays(const EnvConfig& cfg, const std::vector<int32_t>& day_ids,
                                            uint64_t seed, int threads,
                                            const Controller* controller);

}  // namespace vsl::envs

#endif  // VSL_ENVS_TSE_DAYS_H_
