// The closed loop of the microsimulation experiment (paper, "Numerical Experiments"): SUMO
// (src/microsim) with the control layer (src/control) in the loop, the same pipeline the RL
// environment trains on and `vsl plan` deploys. Torch-free: the command that runs it
// (tools/microsim_cmd.cc) loads the TorchScript policy and hands it in as a BufferPolicy.
//
// Every observation.interval_s the simulation's INRIX-like segment speeds of the interval
// that ended latency_s ago and the AV pings of the last fusion window go into
// ControlPipeline::Update; the lane plan's target speeds and ACC gaps go back to the AVs
// (Microsim::SetTargets). Until the first snapshot is published (latency + one interval)
// the AVs drive as humans. Controllers (control/controller.h):
//   none          no pipeline; the AVs drive as humans do;
//   policy        the learned policy's rho_b at every site;
//   constant:<r>  the same path with a constant rho_b = r;
//   mpc           the same path with the optimal planner instead of the buffer design.
// Densities: the policy's and the constants' rho_b are in the policy's training units;
// policy.lane_scale divides them (control::ScaledPolicy) before the one-lane design uses
// them. The observation is speeds (m/s), which need no scaling.
#ifndef VSL_SRC_CLOSED_LOOP_MICROSIM_LOOP_H_
#define VSL_SRC_CLOSED_LOOP_MICROSIM_LOOP_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/controller.h"
#include "src/control/tse.h"
#include "src/microsim/output.h"
#include "src/microsim/scenario.h"

namespace vsl::microsim {
struct AvPing;
}  // namespace vsl::microsim

namespace vsl::closed_loop {

struct LoopSetup {
  microsim::MicrosimOptions sim;
  control::ControlOptions plan;
  double lane_scale = 4.0;  // [policy] lane_scale: training density units / one lane
  // Checks the planner corridor against the simulated one and the latency against the
  // snapshot age limit; vsl::InputError naming `config` and the key.
  void Validate(const std::string& config) const;
};

// The policy the pipeline queries for controller c: the learned one (kPolicy, must not be
// null) or a constant, scaled by lane_scale; null for none and mpc. Checks it against the
// corridor (control::CheckPolicyCompatible).
std::shared_ptr<control::BufferPolicy> PolicyFor(const LoopSetup& s,
                                                 const control::ControllerSpec& c,
                                                 std::shared_ptr<control::BufferPolicy> learned);

// Appends the microsim's AV pings to *out as control pings on lane `lane`, their string ids
// through `keys` (kept for the whole run): two SUMO ids with one 64-bit key would be fused as
// one vehicle, so they are a vsl::InputError naming both.
void AppendPings(const std::vector<microsim::AvPing>& in, int lane,
                 control::VehicleKeyRegistry* keys, std::vector<control::Ping>* out);

// One run (one controller, one seed) in this process, SUMO's files in work_dir (an
// existing directory). libsumo: one simulation per process at a time.
microsim::RunRecord RunClosedLoop(const LoopSetup& s, const control::ControllerSpec& c,
                                  std::shared_ptr<control::BufferPolicy> policy, int64_t seed,
                                  const std::string& work_dir);

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_MICROSIM_LOOP_H_
