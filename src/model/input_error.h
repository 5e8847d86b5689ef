// Errors caused by bad input (configs, CSV, policies). The command line maps them to exit
// code 2; every other exception is a runtime failure (exit 1). The message names the
// offending key (dotted path), value and, where known, file and line.
#ifndef VSL_SRC_MODEL_INPUT_ERROR_H_
#define VSL_SRC_MODEL_INPUT_ERROR_H_

#include <stdexcept>
#include <string>

namespace vsl {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace vsl

#endif  // VSL_SRC_MODEL_INPUT_ERROR_H_
