// printf into a std::string of the size the text needs (report lines built in a library and
// printed by a tool).
#ifndef VSL_SRC_UTIL_STR_PRINTF_H_
#define VSL_SRC_UTIL_STR_PRINTF_H_

#include <algorithm>
#include <cstdio>
#include <string>

namespace vsl::util {

template <class... Args>
std::string StrPrintf(const char* format, Args... args) {
  const int n = std::snprintf(nullptr, 0, format, args...);
  std::string s(static_cast<size_t>(std::max(n, 0)), '\0');
  std::snprintf(s.data(), s.size() + 1, format, args...);
  return s;
}

}  // namespace vsl::util

#endif  // VSL_SRC_UTIL_STR_PRINTF_H_
