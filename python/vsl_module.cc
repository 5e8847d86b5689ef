// `import vsl`: the Python module (issue 30; README "Python"). The errors of bad input
// (vsl::InputError, with file, line and key, the text the CLI prints after "error: ")
// become ValueError, so Python callers can tell bad input from failures (RuntimeError).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "python/bindings.h"
#include "src/planner/frontier_predictor.h"
#include "src/util/input_error.h"

namespace py = pybind11;

namespace vsl::python {

vsl::io::Config LoadConfig(const std::string& path, const py::dict& overrides) {
  std::vector<std::string> sets;
  for (const auto& kv : overrides) {
    const std::string key = py::str(kv.first);
    const py::handle v = kv.second;
    std::string text;
    if (py::isinstance<py::bool_>(v)) {
      text = v.cast<bool>() ? "true" : "false";
    } else if (py::isinstance<py::float_>(v)) {
      // repr is the shortest text that reads back exactly (TOML needs a digit after '.').
      text = py::repr(v).cast<std::string>();
    } else {
      text = py::str(v).cast<std::string>();
    }
    sets.push_back(key + "=" + text);
  }
  return vsl::io::Config::LoadFile(path, sets);
}

envs::EnvConfig LoadEnvConfig(const std::string& path, const py::dict& overrides) {
  const io::Config cfg = LoadConfig(path, overrides);
  envs::EnvConfig env = envs::ParseEnvConfig(cfg.root());
  env.observation.predictor_impl =
      planner::LoadObservationPredictor(env.observation.predictor, path);
  cfg.IgnoreTables(envs::kNonEnvTables);
  cfg.CheckAllKeysUsed();
  return env;
}

}  // namespace vsl::python

PYBIND11_MODULE(vsl, m) {
  m.doc() =
      "vsl: Lagrangian variable speed limits with automated vehicles. VecEnv (Gymnasium "
      "VectorEnv API), analyze (the controllability bound), plan (the runtime speed planner), "
      "evaluate, Policy (an exported TorchScript policy).";
  m.attr("__version__") = VSL_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const vsl::InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  vsl::python::BindVecEnv(m);
  vsl::python::BindTools(m);
}
