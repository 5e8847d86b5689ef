// What `vsl evaluate` reads and reports around envs/evaluation.h (tools/evaluate_cmd.cc
// parses the command line and calls these): the [eval] sweep size, the --baseline
// controllers checked against the env config, the comparison lines against `none`, and the
// figures (time-space speed and target speed per controller, the run's learning curve).
#ifndef VSL_ENVS_EVALUATION_REPORT_H_
#define VSL_ENVS_EVALUATION_REPORT_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/evaluation.h"
#include "src/control/controller.h"
#include "src/io/config.h"

namespace vsl::envs {

// The constants of a sweep: cli_points (--sweep-points) unless 0, else [eval] sweep_points
// (default 7; the key is read either way). vsl::InputError below 2, naming the key or option.
int ReadSweepPoints(const io::Config& config, int cli_points);

// The first seed of the training envs (train.seed + k), where the fair constant is picked:
// `cli_seed` when given, else the config's train.seed, else 1 (the trainer's default).
uint64_t ReadTrainSeed(const io::Config& config, std::optional<uint64_t> cli_seed);

// The --baseline tokens (default: none and sweep with a policy, none without) as registry
// specs: policy refused (it comes from --policy / --checkpoint), constants outside the
// env's action bounds refused (the env would clip them), constant:off only with an "off"
// band. vsl::InputError naming the token and config_path.
std::vector<control::ControllerSpec> ParseEvalBaselines(std::vector<std::string> tokens,
                                                        bool have_policy, const EnvConfig& cfg,
                                                        int sweep_points,
                                                        const std::string& config_path);

// The result of the controller named `name`, or null.
const EvalResult* FindResult(const std::vector<EvalResult>& results, const std::string& name);

// Episode 0 of every result that recorded fields: <dir>/<stem>_<tag>_speed.png (AVs in
// black) and, where a target was set, <stem>_<tag>_target_speed.png (no target drawn as
// vmax); <stem>_learning_curve.png from run_dir when given and it has a curve. dir is
// created. Returns the number of figures written.
int WriteEvaluationFigures(const std::vector<EvalResult>& results, double vmax,
                           const std::string& dir, const std::string& stem,
                           const std::string& run_dir);

}  // namespace vsl::envs

#endif  // VSL_ENVS_EVALUATION_REPORT_H_
