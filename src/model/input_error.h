// Errors caused by bad input (configs, CSV, policies). The command line maps them to exit
// code 2; every other exception is a runtime failure (exit 1). The message names the
// offending key (dotted path), value and, where known, file and line.
#ifndef VSL_SRC_MODEL_INPUT_ERROR_H_
#define VSL_SRC_MODEL_INPUT_ERROR_H_

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace vsl {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// A number as error messages print it: the shortest of %.15g / %.17g that reads back
// exactly, so 0.1 prints as 0.1 and no digit of an offending value is lost.
inline std::string FormatValue(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.15g", v);
  if (std::strtod(buf, nullptr) != v) std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

}  // namespace vsl

#endif  // VSL_SRC_MODEL_INPUT_ERROR_H_
