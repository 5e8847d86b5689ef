// `vsl calibrate` behind its command line (issue 16, issue 25 item 5, issue 26 item 3): the
// fits of calibration.h over a set of run records (ReadRunRecordCells, output.h), the TOML
// fragment of the fitted keys, and the PDE twin, a complete environment config that
// `vsl train`, `vsl evaluate` and `vsl analyze` read as it is.
//
// The twin (TwinConfigToml) is the base env config (--twin-base, e.g. configs/default.toml:
// the observation pipeline, agent, training and reward the shipped policies use) with
//   - [road], [[road.zone]], [boundary]: the fitted FD on the world's corridor (dx 100 m);
//     the zone: the authors' law tabulated (calibration.h TabulateAuthorsZoneLaw) for
//     zone.law = "idm_equilibrium", else the fitted piecewise-linear law (FitZone);
//   - [demand]: the world's flows (+ the on-ramp's, which joins at the zone's start; a
//     constant demand with no per-episode draw: the world has none);
//   - [episode]: the world's duration, initial density the free-flow density of the first
//     demand on the fitted FD (the SUMO metrics exclude the filling of the corridor), severity 1;
//   - [av]: the world's AV share; one lane: the car-following law with no passing (probe
//     fit, else the humans' IDM: s = s0 + l, T), several lanes: the alpha law (probe fit,
//     else the world's [buffer] alpha, else the base's);
//   - the world's planner tables as deployed ([action] if any, [buffer] without its AV-law
//     keys, [bottleneck], [smoothing], [fd], [mpc], [guard], [planner] without corridor keys),
//     the world's observation latency, segment length and interval.
// Its header names the run records it came from.
#ifndef VSL_SRC_MICROSIM_CALIBRATION_REPORT_H_
#define VSL_SRC_MICROSIM_CALIBRATION_REPORT_H_

#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/microsim/calibration.h"
#include "src/microsim/output.h"

namespace vsl::microsim {

struct Calibration {
  std::vector<std::string> fd_files, probe_files;  // runs without / with probes
  MicrosimOptions sim;                             // the first run's
  std::string config_toml;                         // the first run's config
  int lanes = 1;
  FdFit fd;                // the fragment's [fd]: two-parameter least squares
  bool fd_at_jam = false;  // the fragment's [fd] is twin_fd (the two-parameter fit failed)
  FdFit twin_fd;           // the twin's road: fd, or for "idm_equilibrium" FitGreenshieldsAtJam
  ZoneFit zone;
  bool tabulated = false;  // zone.law "idm_equilibrium": the twin's zone is `table`
  ZoneTable table;
  std::string waves;  // one comment line per run without probes
  bool have_av_law = false, have_alpha = false;
  AvLawFit av_law;
  AlphaFit alpha;
};

// The fits over `runs` (all of one corridor). vsl::InputError naming the file and field on
// runs of different corridors, no run without probes, too few cells for a fit.
Calibration Calibrate(const std::vector<RunRecordCells>& runs, const CalibrationOptions& o);

// The fragment under the config key names ([fd], [road], [[road.zone]], [buffer], [av],
// [analysis], the waves), each value with a comment saying what it is.
std::string CalibrationReportToml(const Calibration& c, const CalibrationOptions& o);

// The twin (header comment). base: the base env config; base_name names it in the header.
// vsl::InputError when the world cannot be a PDE twin (platoon demand) or the base lacks a
// table the twin needs.
std::string TwinConfigToml(const Calibration& c, const io::Config& base,
                           const std::string& base_name);

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_CALIBRATION_REPORT_H_
