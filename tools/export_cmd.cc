// `vsl export --checkpoint C --out policy.pt`: writes the TorchScript policy of a training
// checkpoint (DESIGN.md section 7, agents/export.h). C may be a run directory: its best.pt,
// else its newest ckpt_<update>.pt.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "agents/export.h"
#include "src/util/atomic_file.h"
#include "tools/commands.h"

namespace vsl::tools {

int RunExport(int argc, char** argv) {
  CLI::App app{"Write a checkpoint's policy as a TorchScript module.", "vsl export"};
  std::string checkpoint, out;
  app.add_option("--checkpoint", checkpoint, "training checkpoint (.pt) or run directory")
      ->required();
  app.add_option("--out", out, "TorchScript file to write (replaced atomically)")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const std::string ckpt = agents::ResolveCheckpointPath(checkpoint);
  util::CheckOutputPathWritable(out, "--out");
  const agents::ExportInput input =
      agents::LoadExportInput(ckpt, std::string("vsl ") + VSL_VERSION + " export " + ckpt);
  agents::TorchScriptExporter().Export(input, out);
  std::printf("vsl export: wrote %s from %s (obs_dim %zu, rho_b in [%g, %g] veh/m)\n",
              out.c_str(), ckpt.c_str(), input.obs_positions_m.size(), input.rho_b_min,
              input.rho_b_max);
  return 0;
}

}  // namespace vsl::tools
