// `vsl bench`: placeholder until its implementation lands (returns exit 1).
#include <cstdio>

#include "tools/commands.h"

namespace vsl::tools {

int RunBench(int, char**) {
  std::fprintf(stderr, "vsl bench: not implemented yet\n");
  return 1;
}

}  // namespace vsl::tools
