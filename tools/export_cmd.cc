// `vsl export`: placeholder until its implementation lands (returns exit 1).
#include <cstdio>

#include "tools/commands.h"

namespace vsl::tools {

int RunExport(int, char**) {
  std::fprintf(stderr, "vsl export: not implemented yet\n");
  return 1;
}

}  // namespace vsl::tools
