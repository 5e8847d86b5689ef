// Shared helpers for the env tests: the shipped default config with overrides.
#ifndef VSL_TESTS_ENVS_TEST_CONFIG_H_
#define VSL_TESTS_ENVS_TEST_CONFIG_H_

#include <string>
#include <vector>

#include "envs/env_config.h"
#include "envs/env_factory.h"
#include "src/io/config.h"

namespace vsl::envs::testing {

inline std::string DefaultConfigPath() {
  return std::string(VSL_SOURCE_DIR) + "/configs/default.toml";
}

inline EnvConfig LoadEnvConfig(const std::vector<std::string>& overrides = {},
                               const std::string& path = DefaultConfigPath()) {
  vsl::io::Config c = vsl::io::Config::LoadFile(path, overrides);
  EnvConfig e = ParseEnvConfig(c.root());
  c.IgnoreTables(kNonEnvTables);
  c.CheckAllKeysUsed();
  return e;
}

}  // namespace vsl::envs::testing

#endif  // VSL_TESTS_ENVS_TEST_CONFIG_H_
