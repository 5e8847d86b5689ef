#include "src/closed_loop/microsim_config.h"

#include <algorithm>
#include <string>

#include "src/util/input_error.h"

namespace vsl::closed_loop {

MicrosimAction ParseMicrosimAction(const io::Config& config) {
  MicrosimAction a;
  if (auto t = config.root().GetTable("action")) {
    a.rho_b_min_veh_per_m =
        t->CheckRangeOpen("rho_b_min_veh_per_m", t->GetDouble("rho_b_min_veh_per_m"), 0.0, 10.0);
    a.rho_b_max_veh_per_m = t->CheckRangeOpen(
        "rho_b_max_veh_per_m", t->GetDouble("rho_b_max_veh_per_m"), a.rho_b_min_veh_per_m, 10.0);
    a.off_band_veh_per_m = t->GetDouble("off_band_veh_per_m", 0.0);
    if (!(a.off_band_veh_per_m >= 0.0 && a.off_band_veh_per_m <= 10.0))
      t->Fail("off_band_veh_per_m", "value " + FormatValue(a.off_band_veh_per_m) +
                                        " must be in [0, 10] (0: no \"off\" action)");
  }
  return a;
}

design::ControllabilityInput MicrosimSiteInput(const microsim::MicrosimOptions& sim,
                                               const design::DesignOptions& design,
                                               double q_drop_veh_per_s) {
  design::ControllabilityInput in = design::SiteControllability(design, q_drop_veh_per_s);
  in.duration_s = sim.duration_s;
  const bool ramps = sim.ramps.enabled;
  if (ramps) {
    double on_min = sim.ramps.OnFlowAt(sim.demand.times_s, 0.0);
    on_min = std::min(on_min, sim.ramps.OnFlowAt(sim.demand.times_s, sim.duration_s));
    for (double t : sim.demand.times_s)
      if (t >= 0.0 && t <= sim.duration_s)
        on_min = std::min(on_min, sim.ramps.OnFlowAt(sim.demand.times_s, t));
    on_min /= 3600.0;
    in.through_share = 1.0 - sim.ramps.off_share;
    in.joining_veh_per_s = on_min;
  }
  const microsim::DemandOptions demand = sim.demand;
  const microsim::RampOptions ramp = sim.ramps;
  const double length_m = sim.human.length_m;
  in.demand = [demand, ramp, ramps, length_m](double t) {
    if (demand.platoon) return demand.PlatoonRate(t, length_m);
    const double main = demand.FlowAt(t) / 3600.0;
    if (!ramps) return main;
    return (1.0 - ramp.off_share) * main + ramp.OnFlowAt(demand.times_s, t) / 3600.0;
  };
  in.platoon_locks = design.law.car_following &&
                     sim.zone.PlatoonLocks(design.law.jam_spacing_m, design.law.time_headway_s);
  return in;
}

control::ControlOptions ParseMicrosimPlan(const io::Config& config,
                                          const microsim::MicrosimOptions& sim,
                                          const MicrosimAction& action) {
  control::ControlOptions plan;
  plan.guard.enabled = action.off_band_veh_per_m > 0.0;
  control::ParseControlOptions(config, control::CorridorKeys::kRequired, &plan);
  if (plan.guard.enabled)
    plan.guard.site =
        MicrosimSiteInput(sim, plan.design, control::ParseDroppedDischarge(config, plan.design));
  return plan;
}

}  // namespace vsl::closed_loop
