// Builds the traffic environment from a strict TOML config (configs/default.toml documents
// every key). Reads only the environment's tables: [road] (+ [[road.zone]]), [boundary],
// [demand], [episode], [control], [observation], [smoothing], [action], [buffer], [reward],
// [av]. [train], [agent], [output], [eval] belong to the trainer / commands, so
// Config::CheckAllKeysUsed() is the caller's job once every table was read.
// Errors are vsl::InputError "<file>:<line>: key '<table>.<key>': <message>".
#ifndef VSL_ENVS_ENV_FACTORY_H_
#define VSL_ENVS_ENV_FACTORY_H_

#include <memory>
#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/vec_env.h"
#include "src/io/config.h"

namespace vsl::envs {

// Top-level tables of a shared config that belong to the trainer and the commands, not to the
// environment: Config::IgnoreTables(kNonEnvTables) before CheckAllKeysUsed() when only the
// environment has read the config.
inline const std::vector<std::string> kNonEnvTables = {"train", "agent", "output", "eval"};

// Parses and validates (EnvConfig::Validate) the environment tables of root.
EnvConfig ParseEnvConfig(const vsl::io::ConfigTable& root);

// ParseEnvConfig + TrafficVecEnv. threads: 0 = all cores. The seed comes with Reset(seed).
std::unique_ptr<VecEnv> MakeVecEnv(const vsl::io::ConfigTable& root, int num_envs, int threads);

}  // namespace vsl::envs

#endif  // VSL_ENVS_ENV_FACTORY_H_
