// `vsl simulate --config F.toml --out R.h5 [--set key=value]... [--threads N]`
// Runs one scenario (DESIGN.md section 5) and writes its fields (section 6) atomically.
// Frames are recorded at t = 0, output_every_s, 2 output_every_s, ..., t_final_s (the last
// frame exactly at t_final_s). Bad input -> vsl::InputError (exit 2) before any file is
// created; a failure while writing leaves no file (AtomicOutput).
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/io/hdf5_io.h"
#include "src/io/scenario_config.h"
#include "src/model/dynamic_zone.h"
#include "src/model/flux.h"
#include "src/model/moving_bottleneck.h"
#include "src/model/road.h"
#include "src/model/time_stepper.h"
#include "src/util/atomic_file.h"
#include "tools/commands.h"

namespace vsl::tools {
namespace {

// Frame 0 shows the speed each AV would drive at before the first step (Step overwrites
// speed_mps with the speed it actually used): min(V, v(gamma, rho)) in its cell, the
// classical case of the AV ODE (paper eq. E:main).
void SetInitialAvSpeeds(const model::RoadModel& m, model::RoadData& d) {
  for (model::AvState& av : d.avs) {
    if (!av.on_road) continue;
    const int cell = model::AvCell(m, av.position_m);
    av.speed_mps = std::min(model::AvMaxSpeed(d, av, cell),
                            model::Speed(d.gamma[cell], m.rho_max, d.rho[cell]));
  }
}

}  // namespace

int RunSimulate(int argc, char** argv) {
  CLI::App app{
      "Run a scenario (road, initial state, boundaries, AVs with fixed target speeds) and "
      "write density, speed, AV trajectories and counters to HDF5 (DESIGN.md sections 5-6).",
      "vsl simulate"};
  std::string config_path, out_path;
  std::vector<std::string> sets;
  int threads = -1;
  app.add_option("--config", config_path, "scenario config (TOML)")->required();
  app.add_option("--out", out_path, "output HDF5 file (replaced atomically)")->required();
  app.add_option("--set", sets, "override a config key: dotted.key=value (repeatable)")
      ->allow_extra_args(false);
  app.add_option("--threads", threads, "worker threads, overrides sim.threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help exits 0; every other command-line error is bad input (exit 2).
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (threads >= 0) sets.push_back("sim.threads=" + std::to_string(threads));

  // All input checks first, so bad input never creates a file.
  io::Config cfg = io::Config::LoadFile(config_path, sets);
  const io::Scenario sc = io::ParseScenario(cfg.root());
  cfg.CheckAllKeysUsed();
  util::CheckOutputPathWritable(out_path, "--out");
  const model::RoadModel m = model::BuildRoadModel(sc.road);
  model::RoadData d = model::InitRoadData(m, sc.initial_density);
  d.avs = sc.avs;
  d.inflow_veh_per_s = sc.road.inflow_veh_per_s;
  const std::vector<double> times = io::OutputTimes(sc.sim);

  // One road: the thread count only bounds TBB (results never depend on it).
  std::unique_ptr<tbb::global_control> limit;
  if (sc.sim.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  static_cast<size_t>(sc.sim.threads));

  if (!m.dynamic_zones.empty()) model::ApplyDynamicZones(m, d);  // what step 1 will see
  SetInitialAvSpeeds(m, d);
  const double mass0 = d.Mass(m.dx);
  io::FieldRecord rec;
  rec.Init(m, static_cast<int>(d.avs.size()));
  model::Workspace ws;
  for (double t : times) {
    model::AdvanceTo(m, d, t, ws);
    rec.Append(m, d);
  }

  {
    util::AtomicOutput out(out_path);
    io::H5File f = io::H5File::Create(out.temp_path());
    io::WriteRootAttributes(f, cfg.ToToml());
    io::WriteFieldRecord(f, "/", rec);
    f.Close();
    out.Commit();
  }

  // Mass balance (DESIGN.md section 3): mass(T) - mass(0) = inflow - outflow.
  const double mass1 = d.Mass(m.dx);
  const double err = (mass1 - mass0) - (d.cum_inflow_veh - d.cum_outflow_veh);
  const double scale = std::max({mass0, mass1, d.cum_inflow_veh, d.cum_outflow_veh, 1e-300});
  std::printf(
      "vsl simulate: wrote %s: %d frames, %d cells, %d AVs, %lld steps to t = %g s; "
      "mass initial %.9g veh, final %.9g veh, inflow %.9g veh, outflow %.9g veh, "
      "queue %.9g veh, balance error %.3g veh (relative %.3g)\n",
      out_path.c_str(), rec.frames(), m.cells, rec.avs, static_cast<long long>(d.steps), d.t, mass0,
      mass1, d.cum_inflow_veh, d.cum_outflow_veh, d.queue_veh, err, std::fabs(err) / scale);
  return 0;
}

}  // namespace vsl::tools
