// vsl: one binary, subcommands dispatched on argv[1] (DESIGN.md section 4).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "src/util/blas.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace {

struct Command {
  const char* name;
  int (*run)(int, char**);
  const char* help;
};

const Command kCommands[] = {
    {"simulate", vsl::tools::RunSimulate, "run a scenario, write fields to HDF5"},
    {"train", vsl::tools::RunTrain, "train an actor-critic policy from a config"},
    {"export", vsl::tools::RunExport, "write a checkpoint's policy as TorchScript"},
    {"evaluate", vsl::tools::RunEvaluate, "evaluate a policy and baselines headless"},
    {"plan", vsl::tools::RunPlan, "runtime speed planner: TSE in, target-speed plan out"},
    {"analyze", vsl::tools::RunAnalyze, "can this corridor be controlled? (gain bound)"},
    {"microsim", vsl::tools::RunMicrosim, "the paper's experiment in SUMO, planner in the loop"},
    {"tse", vsl::tools::RunTse, "TSE prediction: dataset, train, export, eval"},
    {"calibrate", vsl::tools::RunCalibrate, "fit the PDE's laws to `vsl microsim` Edie cells"},
    {"bench", vsl::tools::RunBench, "throughput figures (simulator, env, planner)"},
};

void Usage(FILE* out) {
  std::fprintf(out, "usage: vsl <command> [options]   (vsl <command> --help)\n\ncommands:\n");
  for (const auto& c : kCommands) std::fprintf(out, "  %-10s %s\n", c.name, c.help);
}

}  // namespace

int main(int argc, char** argv) {
  // The pinned OpenBLAS kernel (src/util/blas.h): the library reads OPENBLAS_CORETYPE in its
  // constructor, so a process started without it re-executes itself once with it set.
  vsl::PinBlasCoretype(argv);
  if (std::getenv("VSL_BLAS_CORETYPE") != nullptr) {
    const std::string bad = vsl::RequestedBlasCoretypeError(vsl::QueryBlas());
    if (!bad.empty()) {
      std::fprintf(stderr, "vsl: error: %s\n", bad.c_str());
      return 2;
    }
  }
  if (argc < 2) {
    Usage(stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    Usage(stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::printf("vsl %s\n", VSL_VERSION);
    return 0;
  }
  for (const auto& c : kCommands) {
    if (cmd != c.name) continue;
    try {
      // The subcommand sees "vsl <cmd>" as its program name.
      return c.run(argc - 1, argv + 1);
    } catch (const vsl::InputError& e) {
      std::fprintf(stderr, "vsl %s: error: %s\n", c.name, e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "vsl %s: failure: %s\n", c.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "vsl: unknown command '%s'\n", cmd.c_str());
  Usage(stderr);
  return 2;
}
