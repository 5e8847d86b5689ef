// The message of the vsl::InputError a call throws ("" when it throws none): the tests of
// every config parser and Validate() compare it against the exact wording.
#ifndef VSL_TESTS_UTIL_ERROR_OF_H_
#define VSL_TESTS_UTIL_ERROR_OF_H_

#include <functional>
#include <string>

#include "src/util/input_error.h"

namespace vsl::test {

inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace vsl::test

#endif  // VSL_TESTS_UTIL_ERROR_OF_H_
