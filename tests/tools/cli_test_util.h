// Shared helpers of the end-to-end tests: run the built binary (VSL_BINARY) and read files.
#ifndef VSL_TESTS_TOOLS_CLI_TEST_UTIL_H_
#define VSL_TESTS_TOOLS_CLI_TEST_UTIL_H_

#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace vsl::testing {

struct Result {
  int code = -1;
  std::string output;  // stdout and stderr
};

// Single-quotes s for /bin/sh.
inline std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs a /bin/sh command line and returns its exit code and combined output.
inline Result RunShell(std::string cmd) {
  cmd += " 2>&1";
  Result r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int status = ::pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// Runs `vsl args...` and returns its exit code and combined output.
inline Result RunVsl(const std::vector<std::string>& args) {
  std::string cmd = Quote(VSL_BINARY);
  for (const auto& a : args) cmd += " " + Quote(a);
  return RunShell(cmd);
}

inline std::string Slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace vsl::testing

#endif  // VSL_TESTS_TOOLS_CLI_TEST_UTIL_H_
