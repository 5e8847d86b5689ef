// `vsl analyze --config F`: can this corridor be controlled at all? Prints, as key=value
// lines, the bottleneck zone's metered capacity and dropped discharge, the AV meter
// ceiling q_meter(w) for the configured alpha, the bound on the throughput gain that
// follows from them, and the demand's excess volume above the metered capacity
// (src/design/controllability.h has the equations). A bound <= 0 is an answer, not bad
// input: exit 0 with `controllable=0` and a one-line `reason=`. Bad input: exit 2.
//
// An env config ([road]) is analysed by envs/corridor_analysis.h, a `vsl microsim` config
// ([corridor] instead of [road]) by src/closed_loop/microsim_analysis.h, in the SUMO
// corridor's own terms. The report is built before anything is printed, so bad input
// prints nothing but the error; the Python module (vsl.analyze) returns the same report.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "envs/corridor_analysis.h"
#include "src/closed_loop/microsim_analysis.h"
#include "src/io/config.h"
#include "src/io/key_value_report.h"
#include "tools/commands.h"

namespace vsl::tools {

int RunAnalyze(int argc, char** argv) {
  CLI::App app{"Can this corridor be controlled? Meter ceiling vs capacity drop (key=value).",
               "vsl analyze"};
  std::string config_path;
  std::vector<std::string> sets;
  double speed_step = 1.0;
  app.add_option("--config", config_path, "environment config (TOML)")->required();
  app.add_option("--set", sets, "dotted.key=value override");
  app.add_option("--speed-step", speed_step, "AV speed step of the meter table (m/s)")
      ->check(CLI::PositiveNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const io::Config cfg = io::Config::LoadFile(config_path, sets);
  const io::KeyValueReport report =
      closed_loop::IsMicrosimConfig(cfg)
          ? closed_loop::AnalyzeMicrosimCorridor(cfg, config_path, speed_step)
          : envs::AnalyzeEnvCorridor(cfg, config_path, speed_step);
  std::fputs(report.Format().c_str(), stdout);
  return 0;
}

}  // namespace vsl::tools
