// `vsl calibrate`: the PDE's laws fitted to SUMO's Edie cells, and the PDE twin
// (src/microsim/calibration_report.h; docs/microsim.md, "Calibration").
//
//   vsl calibrate --microsim M.h5 [--microsim P.h5 ...] [--out fit.toml]
//                 [--twin-out twin.toml --twin-base configs/default.toml]
//                 [--skip-entrance-m 1000] [--zone-margin-m 200]
//
// Inputs are `vsl microsim` run records (one controller, one seed: output.h). --out: the
// fitted keys as a TOML fragment; --twin-out: a complete env config built on --twin-base.
// At least one of the two. Bad input (a missing or unreadable file, a missing dataset or
// attribute, runs from different corridors, too few cells for a fit, a bad base config) ->
// exit 2 naming the file and field, and nothing is written.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "src/io/config.h"
#include "src/microsim/calibration_report.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"
#include "tools/commands.h"

namespace vsl::tools {

int RunCalibrate(int argc, char** argv) {
  CLI::App app{"Fit the PDE's FD, zone law and AV law to `vsl microsim` Edie cells",
               "vsl calibrate"};
  std::vector<std::string> inputs;
  std::string out_path, twin_path, twin_base;
  microsim::CalibrationOptions o;
  app.add_option("--microsim", inputs, "a `vsl microsim` run record (repeatable)");
  app.add_option("--out", out_path, "the fit as a TOML fragment (config key names)");
  app.add_option("--twin-out", twin_path, "the PDE twin: a complete env config (vsl train)");
  app.add_option("--twin-base", twin_base,
                 "the env config the twin takes its observation pipeline, agent and training "
                 "from (e.g. configs/default.toml)");
  app.add_option("--skip-entrance-m", o.skip_entrance_m,
                 "FD: leave out the cells nearer the corridor's entrance (m)");
  app.add_option("--zone-margin-m", o.zone_margin_m,
                 "FD: leave out the cells this near the zone (m)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (inputs.empty()) throw InputError("--microsim is required (a `vsl microsim` run record)");
  if (twin_path.empty() != twin_base.empty())
    throw InputError(twin_path.empty() ? "--twin-base needs --twin-out"
                                       : "--twin-out needs --twin-base (an env config)");
  if (out_path.empty() && twin_path.empty()) throw InputError("--out or --twin-out is required");
  try {
    o.Validate();
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--skip-entrance-m / --zone-margin-m: ") + e.what());
  }
  if (!out_path.empty()) util::CheckOutputPathWritable(out_path, "--out");
  if (!twin_path.empty()) util::CheckOutputPathWritable(twin_path, "--twin-out");
  std::vector<microsim::RunRecordCells> runs;
  for (const std::string& p : inputs) runs.push_back(microsim::ReadRunRecordCells(p));
  const microsim::Calibration cal = microsim::Calibrate(runs, o);
  const std::string text = microsim::CalibrationReportToml(cal, o);
  std::string twin;
  if (!twin_path.empty()) {
    const io::Config base = io::Config::LoadFile(twin_base);
    twin = microsim::TwinConfigToml(cal, base, twin_base);
    // The twin must be what `vsl train` reads: the env's parser and checks, before any write.
    const io::Config check = io::Config::FromString(twin, twin_path + " (the twin)");
    envs::ParseEnvConfig(check.root());
  }
  if (!out_path.empty()) util::WriteFileAtomic(out_path, text);
  if (!twin_path.empty()) util::WriteFileAtomic(twin_path, twin);
  std::printf("%s", text.c_str());
  return 0;
}

}  // namespace vsl::tools
