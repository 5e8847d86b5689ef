// `vsl simulate`: placeholder until its implementation lands (returns exit 1).
#include <cstdio>

#include "tools/commands.h"

namespace vsl::tools {

int RunSimulate(int, char**) {
  std::fprintf(stderr, "vsl simulate: not implemented yet\n");
  return 1;
}

}  // namespace vsl::tools
