// Conservative reconstruction scheme for moving bottlenecks (Chalons, Delle Monache &
// Goatin 2017, Interfaces and Free Boundaries 19); see moving_bottleneck.h. The pass
// itself is in step_kernels.inc (one instance per instruction-set path).
#include "src/model/moving_bottleneck.h"

#include "src/model/step_kernels.h"

namespace vsl::model {

void ApplyMovingBottlenecks(const RoadModel& m, const RoadData& d, double dt,
                            double upstream_demand, double downstream_supply, Workspace& ws) {
  ActiveKernels().apply_moving_bottlenecks(m, d, dt, upstream_demand, downstream_supply, ws);
}

}  // namespace vsl::model
