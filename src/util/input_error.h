// Errors caused by bad input (configs, CSV, policies). The command line maps them to exit
// code 2; every other exception is a runtime failure (exit 1). The message names the
// offending key (dotted path), value and, where known, file and line.
#ifndef VSL_SRC_UTIL_INPUT_ERROR_H_
#define VSL_SRC_UTIL_INPUT_ERROR_H_

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <utility>

namespace vsl {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

// A bad value of a named option. key() is its dotted config path ("buffer.decel_mps2",
// "road.zone[0].end_m"), message() says what is wrong ("must be > 0, got -1"); what() is
// "<key> <message>". Options structs' Validate() throw it; io::WithKeyLocations (the one
// place that attaches a location) re-throws it as "<file>:<line>: key '<key>': <message>".
class KeyError : public InputError {
 public:
  KeyError(std::string key, std::string message)
      : InputError(key + " " + message), key_(std::move(key)), message_(std::move(message)) {}
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  std::string key_, message_;
};

// A number as error messages print it: the shortest of %.15g / %.17g that reads back
// exactly, so 0.1 prints as 0.1 and no digit of an offending value is lost.
inline std::string FormatValue(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.15g", v);
  if (std::strtod(buf, nullptr) != v) std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// The validators' one form: KeyError("<prefix>.<field>", "must be <rule>, got <value>").
[[noreturn]] inline void FailOption(const std::string& prefix, const std::string& field,
                                    double value, const std::string& rule) {
  throw KeyError(prefix.empty() ? field : prefix + "." + field,
                 "must be " + rule + ", got " + FormatValue(value));
}

}  // namespace vsl

#endif  // VSL_SRC_UTIL_INPUT_ERROR_H_
