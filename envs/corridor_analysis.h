// `vsl analyze` of an env config ([road]): can this PDE corridor be controlled at all? The
// bottleneck zone's metered capacity and dropped discharge (at the nominal severity and at
// the episode's severity range), the AV meter ceiling q_meter(w), the bound on the gain
// and the demand's excess volume (src/design/controllability.h has the equations), and the
// longest a buffer holds a vehicle. A bound <= 0 is an answer (controllable=0, reason=).
#ifndef VSL_ENVS_CORRIDOR_ANALYSIS_H_
#define VSL_ENVS_CORRIDOR_ANALYSIS_H_

#include <string>

#include "src/io/config.h"
#include "src/io/key_value_report.h"

namespace vsl::envs {

// Reads the env tables of cfg (ParseEnvConfig; [train], [agent], [output], [eval] are
// ignored), rejects unknown keys, then analyses. config_name is the report's config=.
// The meter table tabulates every speed_step_mps below the free speed (> 0).
io::KeyValueReport AnalyzeEnvCorridor(const io::Config& cfg, const std::string& config_name,
                                      double speed_step_mps);

}  // namespace vsl::envs

#endif  // VSL_ENVS_CORRIDOR_ANALYSIS_H_
