// Explicit time stepping of one road (DESIGN.md sections 3 and 5): Godunov fluxes in
// demand/supply form (Lebacque 1996; exact across gamma jumps, flux.h), the conservative
// moving-bottleneck reconstruction at AV cells (Chalons, Delle Monache & Goatin 2017,
// moving_bottleneck.h), AV ODE dy/dt = min(V, v(rho(y+))) (paper eq. E:main, forward
// Euler), dynamic zones (dynamic_zone.h), boundaries with a point queue, and counters.
#include "src/model/time_stepper.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/model/dynamic_zone.h"
#include "src/model/flux.h"
#include "src/model/moving_bottleneck.h"

namespace vsl::model {
namespace {

// Sum with independent partial sums so the compiler vectorizes it without -ffast-math;
// the summation order is fixed, so results do not depend on threads.
// 32 lanes = four AVX-512 (eight AVX2) accumulators, which hides the add latency.
double BlockedSum(const double* __restrict x, int n) {
  constexpr int kLanes = 32;
  double acc[kLanes] = {};
  int j = 0;
  for (; j + kLanes <= n; j += kLanes) {
    for (int k = 0; k < kLanes; ++k) acc[k] += x[j + k];
  }
  double s = 0.0;
  for (; j < n; ++j) s += x[j];
  for (int k = 0; k < kLanes; ++k) s += acc[k];
  return s;
}

double MaxSpeedBound(const RoadModel& m, const RoadData& d) {
  double g = 0.0;
  for (double x : d.gamma) g = std::max(g, x);
  // Dynamic zones may raise their cells up to the zone's speed limit during the step.
  for (const RoadModel::DynamicZone& z : m.dynamic_zones) g = std::max(g, z.speed_limit_mps);
  return g;
}

}  // namespace

double UpstreamDemand(const RoadModel& m, const RoadData& d, double dt) {
  if (m.upstream == UpstreamBoundary::kFree) return Demand(d.gamma[0], m.rho_max, d.rho[0]);
  // A waiting queue discharges at the capacity of the first cell, but never more than it
  // holds plus what arrives during the step.
  if (d.queue_veh > 0.0) {
    return std::min(std::max(Capacity(d.gamma[0], m.rho_max), d.inflow_veh_per_s),
                    d.inflow_veh_per_s + d.queue_veh / dt);
  }
  return d.inflow_veh_per_s;
}

double DownstreamSupply(const RoadModel& m, const RoadData& d) {
  if (m.downstream == DownstreamBoundary::kOpen) return std::numeric_limits<double>::infinity();
  const int l = m.cells - 1;
  return Supply(d.gamma[l], m.rho_max, d.rho[l]);
}

double StableDt(const RoadModel& m, const RoadData& d) {
  // |f'(rho)| <= gamma on [0, rho_max] (eq. E:flux).
  double dt = m.cfl * m.dx / MaxSpeedBound(m, d);
  // The reconstructed jump moves at V and must cross at most one face per step.
  for (const AvState& av : d.avs) {
    if (!av.on_road) continue;
    const int cell = AvCell(m, av.position_m);
    const double v = std::min(AvMaxSpeed(d, av, cell), d.gamma[cell]);
    if (v > 0.0) dt = std::min(dt, m.dx / v);
  }
  return dt;
}

void Step(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  const int n = m.cells;
  ws.face_flux.resize(n + 1);
  ws.demand.resize(n);
  ws.supply.resize(n);
  if (ws.av_order.capacity() < d.avs.size()) {
    ws.av_order.reserve(d.avs.size());
    ws.face_override.reserve(2 * d.avs.size());
  }
  if (!m.dynamic_zones.empty()) ApplyDynamicZones(m, d);

  double* __restrict rho = d.rho.data();
  const double* __restrict gamma = d.gamma.data();
  double* __restrict dem = ws.demand.data();
  double* __restrict sup = ws.supply.data();
  double* __restrict flux = ws.face_flux.data();
  const double rc = CriticalDensity(m.rho_max);
  const double inv_rho_max = 1.0 / m.rho_max;

  // Demand and supply per cell (flux.h), branch-free so the loop vectorizes.
  for (int j = 0; j < n; ++j) {
    const double a = std::min(rho[j], rc);
    const double b = std::max(rho[j], rc);
    dem[j] = gamma[j] * a * (1.0 - a * inv_rho_max);
    sup[j] = gamma[j] * b * (1.0 - b * inv_rho_max);
  }
  const double up_demand = UpstreamDemand(m, d, dt);
  const double down_supply = DownstreamSupply(m, d);
  flux[0] = std::min(up_demand, sup[0]);
  for (int j = 1; j < n; ++j) {
    const double x = dem[j - 1];
    const double y = sup[j];
    flux[j] = x < y ? x : y;
  }
  flux[n] = std::min(dem[n - 1], down_supply);

  if (!d.avs.empty()) ApplyMovingBottlenecks(m, d, dt, up_demand, down_supply, ws);

  // Counters use the state at the start of the step (left Riemann sums in time); the
  // face fluxes are summed by the trapezoid rule (boundary faces count half).
  const double mass_dx = BlockedSum(rho, n) * m.dx;
  const double face_sum = BlockedSum(flux + 1, n - 1) + 0.5 * (flux[0] + flux[n]);

  // Conservative update rho_j -= dt/dx (F_{j+1/2} - F_{j-1/2}).
  const double lam = dt / m.dx;
  for (int j = 0; j < n; ++j) rho[j] += lam * (flux[j] - flux[j + 1]);

  // AV ODE (forward Euler with the speeds of the correction pass).
  for (size_t i = 0; i < d.avs.size(); ++i) {
    AvState& av = d.avs[i];
    if (!av.on_road) continue;
    av.speed_mps = ws.av_speed[i];
    av.position_m += dt * av.speed_mps;
    if (av.position_m >= m.length_m) av.on_road = false;
  }

  // Boundaries and counters.
  const double in = flux[0] * dt;
  if (m.upstream == UpstreamBoundary::kInflow) {
    const double arrived = d.inflow_veh_per_s * dt;
    d.cum_demand_veh += arrived;
    d.queue_veh += arrived - in;
    // An emptied queue may land a few ulps below zero (in = arrived + queue, rounded);
    // report it as empty. The road's mass balance uses cum_inflow, which is unaffected.
    if (d.queue_veh < 0.0 && d.queue_veh > -1e-9) d.queue_veh = 0.0;
  } else {
    d.cum_demand_veh += in;
  }
  d.cum_inflow_veh += in;
  d.cum_outflow_veh += flux[n] * dt;
  for (size_t k = 0; k < m.probe_faces.size(); ++k) {
    d.cum_probe_veh[k] += flux[m.probe_faces[k]] * dt;
  }
  d.total_travel_time_veh_s += mass_dx * dt;
  d.total_distance_veh_m += face_sum * m.dx * dt;
  d.t += dt;
  ++d.steps;
}

void AdvanceTo(const RoadModel& m, RoadData& d, double t_end, Workspace& ws) {
  // The bound holds for the whole call: static gamma does not change, dynamic zones stay
  // below their speed limit, and an AV's effective V never exceeds its cell's gamma.
  const double dt_max = StableDt(m, d);
  while (d.t < t_end) {
    const double remaining = t_end - d.t;
    // The last step is shortened to land on t_end; a step within round-off of the
    // remainder is taken as the last one so no sliver step is left.
    if (remaining <= dt_max * (1.0 + 1e-12)) {
      Step(m, d, remaining, ws);
      d.t = t_end;
      break;
    }
    Step(m, d, dt_max, ws);
  }
}

}  // namespace vsl::model
