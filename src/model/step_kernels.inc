// The solver's hot loops, one instance per instruction-set path (step_kernels.h, isa.h).
// step_kernels.cc includes this file once per path, inside
//   namespace vsl::model::<path> { ... }
// with VSL_KERNEL_FN set to that path's target attribute; everything here is private to the
// path's namespace, so no two paths share an out-of-line copy of a function.
// No #include here: the headers come before the first instance (their inline functions
// keep the default target and are inlined into every path).
//
// Per-cell arithmetic is the same on every path (no contraction; reductions in a fixed
// order), so every path gives bit-identical results.
//
// The scheme: Godunov fluxes in demand/supply form (Lebacque 1996; exact across gamma
// jumps, flux.h), the conservative moving-bottleneck reconstruction at AV cells (Chalons,
// Delle Monache & Goatin 2017, moving_bottleneck.h), AV ODE dy/dt = min(V, v(rho(y+)))
// (paper eq. E:main, forward Euler), dynamic zones (dynamic_zone.h), boundaries with a
// point queue, and counters (time_stepper.h).

namespace {

// Sum with independent partial sums so the compiler vectorizes it without -ffast-math;
// the summation order is fixed, so results depend neither on threads nor on the path.
// 32 lanes = four AVX-512 (eight AVX2, sixteen SSE2) accumulators, hiding the add latency.
VSL_KERNEL_FN double BlockedSum(const double* __restrict x, int n) {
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

VSL_KERNEL_FN double MaxSpeedBound(const RoadModel& m, const RoadData& d) {
  double g = 0.0;
  for (double x : d.gamma) g = std::max(g, x);
  // Dynamic zones may raise their cells up to the zone's speed limit during the step.
  for (const RoadModel::DynamicZone& z : m.dynamic_zones) g = std::max(g, z.speed_limit_mps);
  return g;
}

// Demand D = f(min(rho, rho_c)) and supply S = f(max(rho, rho_c)) of one cell (flux.h),
// written with 1 / rho_max so that the loops vectorize with multiplications only.
VSL_KERNEL_FN inline double CellDemand(double gamma, double rho, double rc, double inv_rho_max) {
  const double a = std::min(rho, rc);
  return gamma * a * (1.0 - a * inv_rho_max);
}
VSL_KERNEL_FN inline double CellSupply(double gamma, double rho, double rc, double inv_rho_max) {
  const double b = std::max(rho, rc);
  return gamma * b * (1.0 - b * inv_rho_max);
}

}  // namespace

VSL_KERNEL_FN double StableDtKernel(const RoadModel& m, const RoadData& d) {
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

VSL_KERNEL_FN void DynamicZonesKernel(const RoadModel& m, RoadData& d) {
  for (const RoadModel::DynamicZone& z : m.dynamic_zones) {
    double s = 0.0;
    for (int j = z.first_cell; j < z.last_cell; ++j) s += d.rho[j];
    const double mean = s / (z.last_cell - z.first_cell);
    const double g = DynamicZoneSpeed(z.law, z.speed_limit_mps, mean);
    for (int j = z.first_cell; j < z.last_cell; ++j) d.gamma[j] = g;
  }
}

VSL_KERNEL_FN void MovingBottlenecksKernel(const RoadModel& m, const RoadData& d, double dt,
                                           double upstream_demand, double downstream_supply,
                                           Workspace& ws) {
  const int n_av = static_cast<int>(d.avs.size());
  ws.av_speed.assign(n_av, 0.0);
  ws.av_cell.resize(n_av);
  ws.av_shock.resize(n_av);
  ws.av_order.resize(n_av);  // within the capacity reserved by the caller: no allocation
  int* __restrict cell_of = ws.av_cell.data();
  int* __restrict order = ws.av_order.data();
  // AVs usually come in cell order already (the environment inserts new AVs upstream, at
  // the front), so the sort by (cell, index) runs only when they do not.
  int count = 0;
  bool in_order = true;
  for (int i = 0, prev = 0; i < n_av; ++i) {
    const AvState& av = d.avs[i];
    cell_of[i] = -1;
    if (!av.on_road) continue;
    const int cell = AvCell(m, av.position_m);
    cell_of[i] = cell;
    in_order &= cell >= prev;
    prev = cell;
    order[count++] = i;
  }
  ws.av_order.resize(count);
  if (!in_order) {
    std::sort(order, order + count, [cell_of](int a, int b) {
      return cell_of[a] != cell_of[b] ? cell_of[a] < cell_of[b] : a < b;
    });
  }

  // One pass over the AVs in cell order: steps 1-4 of moving_bottleneck.h per AV (branch-
  // free, so that consecutive AVs overlap), and per cell the most restrictive reconstruction
  // (lowest f(rho_hat); ties: downstream-most, then lower index), written when the next
  // cell starts. Cells come in increasing order, so a face shared with the previous
  // reconstructed cell was written last and takes the smaller flux (one flux per face).
  const int n = m.cells;
  const double rho_max = m.rho_max;
  const double* __restrict gamma_of = d.gamma.data();
  const double* __restrict rho = d.rho.data();
  const double rc = CriticalDensity(rho_max);
  const double inv_rho_max = 1.0 / rho_max;
  double* __restrict face_flux = ws.face_flux.data();
  double* __restrict av_speed = ws.av_speed.data();
  AvShock* __restrict shocks = ws.av_shock.data();
  int last_face = -1;
  int group_cell = -1;
  int best = -1;  // AV index of the cell's reconstruction, -1: none yet
  double best_f = 0.0, best_pos = 0.0, best_left = 0.0, best_right = 0.0, best_speed = 0.0;
  auto flush = [&] {
    if (best < 0) return;
    av_speed[best] = best_speed;
    face_flux[group_cell] =
        last_face == group_cell ? std::min(face_flux[group_cell], best_left) : best_left;
    face_flux[group_cell + 1] = best_right;
    last_face = group_cell + 1;
    ++ws.reconstructed_cells;
  };
  for (int q = 0; q < count; ++q) {
    const int i = order[q];
    const AvState& av = d.avs[i];
    const int cell = cell_of[i];
    if (cell != group_cell) {
      flush();
      group_cell = cell;
      best = -1;
    }
    const double gamma = gamma_of[cell];
    const double v = AvMaxSpeed(d, av, cell);
    AvShock& shock = shocks[i];
    if (av.law == AvLaw::kAlpha) {
      if (!shock.Matches(gamma, rho_max, av.alpha, v))
        shock = MakeAvShock(gamma, rho_max, av.alpha, v);
    } else if (!shock.MatchesCarFollowing(gamma, rho_max, av.jam_spacing_m, av.time_headway_s, v)) {
      shock = MakeCarFollowingAvShock(gamma, rho_max, av.jam_spacing_m, av.time_headway_s, v);
    }
    const double rho_m = rho[cell];
    const double speed_m = Speed(gamma, rho_max, rho_m);
    const CellReconstruction rec = ReconstructAvCell(
        shock, rho_max, speed_m, rho[std::max(cell - 1, 0)], rho_m, rho[std::min(cell + 1, n - 1)],
        cell > 0 ? CellDemand(gamma_of[cell - 1], rho[cell - 1], rc, inv_rho_max) : upstream_demand,
        cell + 1 < n ? CellSupply(gamma_of[cell + 1], rho[cell + 1], rc, inv_rho_max)
                     : downstream_supply,
        m.dx, dt);
    av_speed[i] = std::min(v, speed_m);
    const double f = shock.flux_hat;
    const bool take = rec.reconstructed &
                      ((best < 0) | (f < best_f) | ((f == best_f) & (av.position_m > best_pos)));
    best = take ? i : best;
    best_f = take ? f : best_f;
    best_pos = take ? av.position_m : best_pos;
    best_left = take ? rec.left_flux : best_left;
    best_right = take ? rec.right_flux : best_right;
    best_speed = take ? rec.av_speed : best_speed;
  }
  flush();
}

VSL_KERNEL_FN void StepKernel(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  const int n = m.cells;
  ws.face_flux.resize(n + 1);
  if (ws.av_order.capacity() < d.avs.size()) ws.av_order.reserve(d.avs.size());
  if (!m.dynamic_zones.empty()) DynamicZonesKernel(m, d);

  double* __restrict rho = d.rho.data();
  const double* __restrict gamma = d.gamma.data();
  double* __restrict flux = ws.face_flux.data();
  const double rc = CriticalDensity(m.rho_max);
  const double inv_rho_max = 1.0 / m.rho_max;

  // Face fluxes min(D_{j-1}, S_j) straight from the densities (branch-free: vectorizes).
  const double up_demand = UpstreamDemand(m, d, dt);
  const double down_supply = DownstreamSupply(m, d);
  flux[0] = std::min(up_demand, CellSupply(gamma[0], rho[0], rc, inv_rho_max));
  for (int j = 1; j < n; ++j) {
    const double x = CellDemand(gamma[j - 1], rho[j - 1], rc, inv_rho_max);
    const double y = CellSupply(gamma[j], rho[j], rc, inv_rho_max);
    flux[j] = x < y ? x : y;
  }
  flux[n] = std::min(CellDemand(gamma[n - 1], rho[n - 1], rc, inv_rho_max), down_supply);
  ws.reconstructed_cells = 0;
  if (!d.avs.empty()) MovingBottlenecksKernel(m, d, dt, up_demand, down_supply, ws);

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

VSL_KERNEL_FN void AdvanceToKernel(const RoadModel& m, RoadData& d, double t_end, Workspace& ws) {
  // The bound holds for the whole call: static gamma does not change, dynamic zones stay
  // below their speed limit, and an AV's effective V never exceeds its cell's gamma.
  const double dt_max = StableDtKernel(m, d);
  while (d.t < t_end) {
    const double remaining = t_end - d.t;
    // The last step is shortened to land on t_end; a step within round-off of the
    // remainder is taken as the last one so no sliver step is left.
    if (remaining <= dt_max * (1.0 + 1e-12)) {
      StepKernel(m, d, remaining, ws);
      d.t = t_end;
      break;
    }
    StepKernel(m, d, dt_max, ws);
  }
}

// The benchmark's bare Godunov step (Lebacque 1996 demand/supply form, free boundaries):
// demand and supply per cell, face fluxes min(D_{j-1}, S_j), conservative update.
VSL_KERNEL_FN void BareGodunovStep(double* __restrict rho, double* __restrict dem,
                                   double* __restrict sup, double* __restrict flux, int n,
                                   double gamma, double rho_max, double lam) {
  const double rc = 0.5 * rho_max;
  const double inv = 1.0 / rho_max;
  for (int j = 0; j < n; ++j) {
    const double a = std::min(rho[j], rc);
    const double b = std::max(rho[j], rc);
    dem[j] = gamma * a * (1.0 - a * inv);
    sup[j] = gamma * b * (1.0 - b * inv);
  }
  flux[0] = std::min(dem[0], sup[0]);
  for (int j = 1; j < n; ++j) {
    const double x = dem[j - 1];
    const double y = sup[j];
    flux[j] = x < y ? x : y;
  }
  flux[n] = std::min(dem[n - 1], sup[n - 1]);
  for (int j = 0; j < n; ++j) rho[j] += lam * (flux[j] - flux[j + 1]);
}

constexpr SolverKernels kKernels = {&StableDtKernel,     &StepKernel,
                                    &AdvanceToKernel,    &MovingBottlenecksKernel,
                                    &DynamicZonesKernel, &BareGodunovStep};
