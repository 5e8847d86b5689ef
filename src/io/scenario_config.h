// Scenario schema of DESIGN.md section 5, read from a strict ConfigTable.
// Every check names the dotted key, the value and the file:line (via ConfigTable::Fail /
// CheckRange) so the command line can exit 2 with a useful message.
//
// ParseScenario reads [road], [initial], [boundary], [av] and [sim] only: other tools add
// their own tables, so Config::CheckAllKeysUsed() is the caller's job, after every table was
// read. The pieces (ParseRoad, ParseBoundary, ...) are exposed for the RL environment,
// which builds its roads from the same tables.
#ifndef VSL_SRC_IO_SCENARIO_CONFIG_H_
#define VSL_SRC_IO_SCENARIO_CONFIG_H_

#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/model/road.h"

namespace vsl::io {

// [sim] options other than cfl (which is a property of the numerics and goes to
// RoadSpec::cfl).
struct SimOptions {
  double t_final_s = 60.0;
  double output_every_s = 1.0;
  int threads = 0;  // 0 = all cores; results do not depend on it
};

struct Scenario {
  model::RoadSpec road;                 // geometry, zones, probes, boundary, cfl
  std::vector<double> initial_density;  // veh/m, one value per cell
  std::vector<model::AvState> avs;      // AV i has id i
  SimOptions sim;
};

// The sub-table parent.key, or InputError "missing required table [key]".
ConfigTable RequireTable(const ConfigTable& parent, const std::string& key);

// [road]: length_m, cells, rho_max_veh_per_m, speed_limit_mps, optional probes_m = [...]
// and any number of [[road.zone]] (start_m, end_m, speed_limit_mps, dynamic; dynamic zones
// also onset_density_veh_per_m, full_density_veh_per_m, congested_speed_limit_mps, or instead
// the tabulated law table_density_veh_per_m = [...], table_speed_mps = [...]).
// Boundary kinds and cfl keep their RoadSpec defaults.
model::RoadSpec ParseRoad(const ConfigTable& road);

// One [[road.zone]] entry on a road of the given length and rho_max.
model::ZoneSpec ParseZone(const ConfigTable& zone, double length_m, double rho_max_veh_per_m);

// [boundary]: upstream = "free" | "inflow", inflow_veh_per_s (required for "inflow"; read and
// range-checked but unused for "free"), downstream = "free" | "open". Sets them on spec.
// With no [boundary] table (nullptr) the spec is left at free / free.
void ParseBoundary(const ConfigTable* boundary, model::RoadSpec& spec);

// [initial]: density_veh_per_m (uniform) and [[initial.piece]] start_m, end_m,
// density_veh_per_m overrides (later pieces win). A cell takes the value of the last piece
// containing its centre. Returns one density per cell of spec.
std::vector<double> ParseInitialDensity(const ConfigTable& initial, const model::RoadSpec& spec);

// [[av]] entries of root: position_m in [0, length_m), max_speed_mps > 0, alpha in (0, 1).
std::vector<model::AvState> ParseAvs(const ConfigTable& root, const model::RoadSpec& spec);

// [sim]: t_final_s > 0 (required), cfl in (0, 1] (default 0.9, stored in spec.cfl),
// output_every_s > 0 (default 1), threads >= 0 (default 0).
SimOptions ParseSim(const ConfigTable& sim, model::RoadSpec& spec);

// Everything above, then RoadSpec::Validate() as a final model-side check.
Scenario ParseScenario(const ConfigTable& root);

// Output times 0, dt, 2 dt, ..., t_final (the last one exactly t_final, even when t_final
// is not a multiple of dt; a remainder below 1e-9 dt is absorbed into the last frame).
std::vector<double> OutputTimes(const SimOptions& sim);

// Parses the enum words of [boundary] (exposed for tests / other tables).
model::UpstreamBoundary ParseUpstream(const ConfigTable& t, const std::string& key);
model::DownstreamBoundary ParseDownstream(const ConfigTable& t, const std::string& key);
// The AV law word ("alpha" | "car_following", src/model/road.h AvLaw) at key, def when absent;
// the env's [av], the planner's [buffer] and [[av]] of `vsl simulate` all read it here.
model::AvLaw ParseAvLaw(const ConfigTable& t, const std::string& key, model::AvLaw def);

}  // namespace vsl::io

#endif  // VSL_SRC_IO_SCENARIO_CONFIG_H_
