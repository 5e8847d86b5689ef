// `vsl evaluate`: placeholder until its implementation lands (returns exit 1).
#include <cstdio>

#include "tools/commands.h"

namespace vsl::tools {

int RunEvaluate(int, char**) {
  std::fprintf(stderr, "vsl evaluate: not implemented yet\n");
  return 1;
}

}  // namespace vsl::tools
