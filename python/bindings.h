// The parts of the `vsl` Python module (vsl_module.cc defines the module and its errors).
#ifndef VSL_PYTHON_BINDINGS_H_
#define VSL_PYTHON_BINDINGS_H_

#include <pybind11/pybind11.h>

#include <string>
#include <vector>

#include "envs/env_config.h"
#include "src/io/config.h"

namespace vsl::python {

// vsl.VecEnv and the fallback vsl.Box space (vec_env_binding.cc).
void BindVecEnv(pybind11::module_& m);
// vsl.analyze, vsl.plan, vsl.evaluate, vsl.Policy (tools_binding.cc).
void BindTools(pybind11::module_& m);

// A config file with Python overrides {"dotted.key": value}, as `--set dotted.key=value`
// would give them (bool -> true/false, str as a bare word or TOML value, numbers as
// Python prints them exactly). Bad files and keys raise ValueError (vsl::InputError).
vsl::io::Config LoadConfig(const std::string& path, const pybind11::dict& overrides);
// The env tables of that config (envs::ParseEnvConfig, its observation.predictor loaded),
// every other key checked as the commands do ([train], [agent], [output], [eval] ignored).
vsl::envs::EnvConfig LoadEnvConfig(const std::string& path, const pybind11::dict& overrides);

}  // namespace vsl::python

#endif  // VSL_PYTHON_BINDINGS_H_
