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

// The conservative update rho_j += lam (F_j - F_{j+1}) in one pass with the two sums the
// counters need: mass, the densities before the update, and faces, flux[1 .. n-1]. Each
// sum has independent partial sums so that the compiler vectorizes it without
// -ffast-math (32 lanes = four AVX-512, eight AVX2, sixteen SSE2 accumulators, hiding
// the add latency), in a fixed order, so results depend neither on threads nor on the
// path; the data are read once. Each sum is, in this order: 0.0, plus its tail (the
// elements after its last full block) one by one, plus the 32 partial sums in order.
//
// A tail is a serial chain of up to 31 dependent additions, at 512 cells about as long
// as the whole block loop. The tails read nothing the block loop writes (fluxes, and
// densities past the blocks), so they are added inside the block loop, a few per block,
// where the out-of-order core overlaps them with the vector work; what is left of them
// follows the loop. The same additions in the same order: the same bits.
VSL_KERNEL_FN void FusedUpdateAndSums(double* __restrict rho, const double* __restrict flux, int n,
                                      double lam, double* mass, double* faces) {
  constexpr int kLanes = 32;
  // Tail additions per block: 15 blocks (512 cells) take a whole tail of 31.
  constexpr int kTailPerBlock = 3;
  double am[kLanes] = {}, af[kLanes] = {};
  // Where the blocks end: the face sum's blocks cover flux[1 .. jf]; the mass sum has one
  // more full block when n is a multiple of kLanes.
  const int jf = (n - 1) / kLanes * kLanes;
  const int jm = jf + kLanes <= n ? jf + kLanes : jf;
  double f = 0.0;  // the face sum's tail, flux[1 + jf .. n - 1]
  double s = 0.0;  // the mass sum's tail, rho[jm .. n - 1] before the update
  int tf = jf, tm = jm;
  for (int j = 0; j < jf; j += kLanes) {  // full blocks of both sums
    for (int k = 0; k < kLanes; ++k) {
      am[k] += rho[j + k];
      af[k] += flux[1 + j + k];
      rho[j + k] += lam * (flux[j + k] - flux[j + k + 1]);
    }
    for (int r = 0; r < kTailPerBlock && tf < n - 1; ++r, ++tf) f += flux[1 + tf];
    for (int r = 0; r < kTailPerBlock && tm < n; ++r, ++tm) s += rho[tm];
  }
  for (; tf < n - 1; ++tf) f += flux[1 + tf];
  for (; tm < n; ++tm) s += rho[tm];
  if (jm > jf) {
    for (int k = 0; k < kLanes; ++k) am[k] += rho[jf + k];
  }
  for (int t = jf; t < n; ++t) rho[t] += lam * (flux[t] - flux[t + 1]);
  for (int k = 0; k < kLanes; ++k) f += af[k];
  for (int k = 0; k < kLanes; ++k) s += am[k];
  *mass = s;
  *faces = f;
}

// max(0, gamma_j, zone speed limits). With independent running maxima, so that the loop
// vectorizes (one serial max per cell took a tenth of AdvanceTo's time in `vsl bench
// simulator` at 512 cells, 12 steps per call: latency-bound, 4 cycles a cell). The
// result is the same number as one running max in cell order: a maximum does not depend
// on the order, and every running max starts at +0.0 and takes x only when it is strictly
// larger (std::max keeps its first argument on ties and NaN), so no -0.0 and no NaN ever
// enters and the largest value has one bit pattern.
VSL_KERNEL_FN double MaxSpeedBound(const RoadModel& m, const RoadData& d) {
  constexpr int kLanes = 32;
  const double* __restrict gamma = d.gamma.data();
  const int n = static_cast<int>(d.gamma.size());
  double acc[kLanes] = {};
  int j = 0;
  for (; j + kLanes <= n; j += kLanes) {
    for (int k = 0; k < kLanes; ++k) {
      // std::max(acc[k], x) spelled out: GCC vectorizes this form (vmaxpd), not the call.
      const double a = acc[k];
      const double x = gamma[j + k];
      acc[k] = a < x ? x : a;
    }
  }
  double g = 0.0;
  for (; j < n; ++j) g = std::max(g, gamma[j]);
  for (int k = 0; k < kLanes; ++k) g = std::max(g, acc[k]);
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

// Pass 1 of the AV pass: per row q (an AV on the road, AvRows) its cell (AvCell), V
// (AvMaxSpeed of its max speed vmax) and its cell states: gamma, the densities of the cell
// and its neighbours, the demand at its left face and the supply at its right face (the
// boundary values at the road's ends). A neighbour's index is clamped before it is read and
// the boundary value selected after, so the loop has no branch; a function of its own with
// restrict parameters, so that it vectorizes (gathers) on the AVX2 and AVX-512 paths.
template <bool kTarget>
VSL_KERNEL_FN __attribute__((noinline)) void GatherColumns(
    int count, int n, double dx, double rc, double inv_rho_max, double upstream_demand,
    double downstream_supply, const double* __restrict gamma, const double* __restrict rho,
    const double* __restrict target, const double* __restrict pos, const double* __restrict vmax,
    double* __restrict v, double* __restrict g_out, double* __restrict rl_out,
    double* __restrict rm_out, double* __restrict rr_out, double* __restrict dl_out,
    double* __restrict sr_out, int* __restrict row_cell) {
  for (int q = 0; q < count; ++q) {
    // AvCell's clamp(floor(y / dx)) with the conversion's truncation instead of floor, which
    // GCC does not vectorize here: the same cell, since truncation and floor agree for
    // y / dx >= 0 and both give an int <= 0 (clamped to 0) below.
    const int cell = std::clamp(static_cast<int>(pos[q] / dx), 0, n - 1);
    row_cell[q] = cell;
    // std::min(vq, target) and std::max(vq, 0.0) spelled out (the same selections): GCC
    // vectorizes these forms, not the calls, whose reference results read through a
    // selected pointer.
    double vq = vmax[q];
    if constexpr (kTarget) {
      const double t = target[cell];
      vq = t < vq ? t : vq;
    }
    v[q] = vq < 0.0 ? 0.0 : vq;
    g_out[q] = gamma[cell];
    const int l = std::max(cell - 1, 0), r = std::min(cell + 1, n - 1);
    rl_out[q] = rho[l];
    rm_out[q] = rho[cell];
    rr_out[q] = rho[r];
    const double dl = CellDemand(gamma[l], rho[l], rc, inv_rho_max);
    const double sr = CellSupply(gamma[r], rho[r], rc, inv_rho_max);
    dl_out[q] = cell > 0 ? dl : upstream_demand;
    sr_out[q] = cell + 1 < n ? sr : downstream_supply;
  }
}

// Pass 2 of MovingBottlenecksKernel over the gathered columns: MakeAvShock (av_shock.h)
// and ReconstructAvCell (moving_bottleneck.h) per AV. A function of its own with restrict
// parameters, because inside the kernel GCC does not vectorize the loop; here it does
// (AVX2, AVX-512), and each lane does the scalar operations of those two.
VSL_KERNEL_FN __attribute__((noinline)) void ReconstructColumns(
    int count, double rho_max, double dx, double dt, const double* __restrict g_in,
    const double* __restrict v_in, const double* __restrict a_in, const double* __restrict rl_in,
    const double* __restrict rm_in, const double* __restrict rr_in, const double* __restrict dl_in,
    const double* __restrict sr_in, double* __restrict f_out, double* __restrict rec_out,
    double* __restrict l_out, double* __restrict r_out, double* __restrict s_out,
    double* __restrict free_out) {
  for (int q = 0; q < count; ++q) {
    const AvShock shock = MakeAvShock(g_in[q], rho_max, a_in[q], v_in[q]);
    const double speed_m = Speed(g_in[q], rho_max, rm_in[q]);
    const CellReconstruction rec = ReconstructAvCell(shock, rho_max, speed_m, rl_in[q], rm_in[q],
                                                     rr_in[q], dl_in[q], sr_in[q], dx, dt);
    f_out[q] = shock.flux_hat;
    rec_out[q] = rec.reconstructed ? 1.0 : 0.0;
    l_out[q] = rec.left_flux;
    r_out[q] = rec.right_flux;
    s_out[q] = rec.av_speed;
    free_out[q] = std::min(v_in[q], speed_m);
  }
}

}  // namespace

VSL_KERNEL_FN double StableDtKernel(const RoadModel& m, const RoadData& d) {
  // |f'(rho)| <= gamma on [0, rho_max] (eq. E:flux).
  double dt = m.cfl * m.dx / MaxSpeedBound(m, d);
  // The reconstructed jump moves at V and must cross at most one face per step: dt <= dx / V
  // with V = min(V_av, gamma_cell) <= the bound. With cfl <= 1 that holds already, in
  // floating point too (rounding is monotone: fl(cfl dx) <= dx, so fl(fl(cfl dx) / bound) <=
  // fl(dx / bound) <= fl(dx / V)), so only a model with cfl > 1 (BuildRoadModel refuses
  // one) loops over the AVs; the result is the same number.
  if (!(m.cfl > 1.0)) return dt;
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

namespace {

// The AVs on the road into ws.rows, in index order (AvRows, time_stepper.h).
VSL_KERNEL_FN void LoadAvRows(const RoadData& d, Workspace& ws) {
  AvRows& r = ws.rows;
  const int n_av = static_cast<int>(d.avs.size());
  r.Resize(n_av);
  int count = 0;
  bool all_alpha = true;
  for (int i = 0; i < n_av; ++i) {
    const AvState& av = d.avs[i];
    if (!av.on_road) continue;
    r.index[count] = i;
    r.position[count] = av.position_m;
    r.max_speed[count] = av.max_speed_mps;
    r.alpha[count] = av.alpha;
    r.speed[count] = av.speed_mps;
    all_alpha &= av.law == AvLaw::kAlpha;
    ++count;
  }
  r.Resize(count);
  r.all_alpha = all_alpha;
  if (!all_alpha) ws.av_shock.resize(n_av);
}

// The rows' positions and speeds back into their AVs.
VSL_KERNEL_FN void StoreAvRows(RoadData& d, const Workspace& ws) {
  const AvRows& r = ws.rows;
  for (std::size_t q = 0; q < r.size(); ++q) {
    AvState& av = d.avs[r.index[q]];
    av.position_m = r.position[q];
    av.speed_mps = r.speed[q];
  }
}

// Puts column c in the order perm (c[q] <- c[perm[q]]) through tmp.
template <typename T>
VSL_KERNEL_FN void PermuteColumn(const std::vector<int>& perm, std::vector<T>& c,
                                 std::vector<T>& tmp) {
  tmp.resize(c.size());
  for (std::size_t q = 0; q < c.size(); ++q) tmp[q] = c[perm[q]];
  c.swap(tmp);
}

// The rows sorted by (cell, index), given each row's cell: an insertion sort of a
// permutation (the rows come nearly in order: AVs rarely pass one another), then each
// column permuted. No two rows share an index, so the order is total and unique.
VSL_KERNEL_FN void SortRows(Workspace& ws) {
  AvRows& r = ws.rows;
  const int count = static_cast<int>(r.size());
  const int* cell = ws.row_cell.data();
  const int* index = r.index.data();
  auto before = [&](int a, int b) {
    return cell[a] != cell[b] ? cell[a] < cell[b] : index[a] < index[b];
  };
  std::vector<int>& perm = ws.perm;
  perm.resize(count);
  for (int q = 0; q < count; ++q) {
    const int p = q;
    int j = q;
    while (j > 0 && before(p, perm[j - 1])) {
      perm[j] = perm[j - 1];
      --j;
    }
    perm[j] = p;
  }
  PermuteColumn(perm, r.index, ws.sort_tmp_int);
  PermuteColumn(perm, r.position, ws.sort_tmp);
  PermuteColumn(perm, r.max_speed, ws.sort_tmp);
  PermuteColumn(perm, r.alpha, ws.sort_tmp);
  PermuteColumn(perm, r.speed, ws.sort_tmp);
}

// The AV pass of one step on ws.rows (moving_bottleneck.h): reads d.rho and d.gamma,
// overwrites ws.face_flux at the faces of reconstructed cells, leaves the rows in (cell,
// index) order with each row's speed for this step in the kFreeSpeed column, and counts
// the reconstructed cells into ws.reconstructed_cells.
VSL_KERNEL_FN void AvPass(const RoadModel& m, const RoadData& d, double dt, double upstream_demand,
                          double downstream_supply, Workspace& ws) {
  AvRows& rows = ws.rows;
  const int count = static_cast<int>(rows.size());
  const double rho_max = m.rho_max;
  const double* __restrict gamma_of = d.gamma.data();
  const double* __restrict rho = d.rho.data();
  const double rc = CriticalDensity(rho_max);
  const double inv_rho_max = 1.0 / rho_max;
  using Col = MovingBottleneckScratch;
  MovingBottleneckScratch& sc = ws.mb;
  sc.Resize(count);
  ws.row_cell.resize(count);
  int* __restrict row_cell = ws.row_cell.data();

  // Pass 1 (gather, in row order): each row's cell, V and cell states.
  auto gather = [&] {
    if (d.target_speed.empty()) {
      GatherColumns<false>(count, m.cells, m.dx, rc, inv_rho_max, upstream_demand,
                           downstream_supply, gamma_of, rho, nullptr, rows.position.data(),
                           rows.max_speed.data(), sc.col(Col::kV), sc.col(Col::kGamma),
                           sc.col(Col::kRhoL), sc.col(Col::kRhoM), sc.col(Col::kRhoR),
                           sc.col(Col::kDemandL), sc.col(Col::kSupplyR), row_cell);
    } else {
      GatherColumns<true>(count, m.cells, m.dx, rc, inv_rho_max, upstream_demand, downstream_supply,
                          gamma_of, rho, d.target_speed.data(), rows.position.data(),
                          rows.max_speed.data(), sc.col(Col::kV), sc.col(Col::kGamma),
                          sc.col(Col::kRhoL), sc.col(Col::kRhoM), sc.col(Col::kRhoR),
                          sc.col(Col::kDemandL), sc.col(Col::kSupplyR), row_cell);
    }
  };
  gather();
  // The rows keep the last step's (cell, index) order; an AV that moved past another's cell
  // breaks it, and then the rows are sorted and gathered again (the same numbers, row by row).
  // (Counted in ints, so that the loop vectorizes.)
  int out_of_order = 0;
  {
    const int* __restrict index = rows.index.data();
    for (int q = 1; q < count; ++q)
      out_of_order |= (row_cell[q] < row_cell[q - 1]) |
                      ((row_cell[q] == row_cell[q - 1]) & (index[q] < index[q - 1]));
  }
  if (out_of_order != 0) {
    SortRows(ws);
    gather();
  }
  const double* a_in = rows.alpha.data();
  if (!rows.all_alpha) {
    // The one-lane law's alpha_cf(V), kept per AV while (gamma, s, T, V) hold (two square
    // roots saved; a kept value is the number a recomputation gives).
    double* a_col = sc.col(Col::kAlpha);
    const double* g_col = sc.col(Col::kGamma);
    const double* v_col = sc.col(Col::kV);
    for (int q = 0; q < count; ++q) {
      const AvState& av = d.avs[rows.index[q]];
      a_col[q] = rows.alpha[q];
      if (av.law == AvLaw::kAlpha) continue;
      AvShock& shock = ws.av_shock[rows.index[q]];
      if (!shock.MatchesCarFollowing(g_col[q], rho_max, av.jam_spacing_m, av.time_headway_s,
                                     v_col[q]))
        shock = MakeCarFollowingAvShock(g_col[q], rho_max, av.jam_spacing_m, av.time_headway_s,
                                        v_col[q]);
      a_col[q] = shock.alpha;
    }
    a_in = a_col;
  }

  // Pass 2 (independent per AV, so it vectorizes across AVs): the shock states and steps
  // 1-4 of moving_bottleneck.h; the numbers are the scalar functions' on every path
  // (tests/model/step_kernels_test.cc holds the pass to them).
  ReconstructColumns(count, rho_max, m.dx, dt, sc.col(Col::kGamma), sc.col(Col::kV), a_in,
                     sc.col(Col::kRhoL), sc.col(Col::kRhoM), sc.col(Col::kRhoR),
                     sc.col(Col::kDemandL), sc.col(Col::kSupplyR), sc.col(Col::kFluxHat),
                     sc.col(Col::kReconstructed), sc.col(Col::kLeft), sc.col(Col::kRight),
                     sc.col(Col::kRecSpeed), sc.col(Col::kFreeSpeed));

  // Pass 3 (in cell order): per cell the most restrictive reconstruction (lowest
  // f(rho_hat); ties: downstream-most, then lower index), written when the next cell
  // starts. Cells come in increasing order, so a face shared with the previous
  // reconstructed cell was written last and takes the smaller flux (one flux per face).
  // A row whose reconstruction does not apply takes no part (it moves at its free speed),
  // so the loop runs over the reconstructing rows only, listed first (branch-free).
  const double* __restrict f_out = sc.col(Col::kFluxHat);
  const double* __restrict rec_out = sc.col(Col::kReconstructed);
  const double* __restrict l_out = sc.col(Col::kLeft);
  const double* __restrict r_out = sc.col(Col::kRight);
  const double* __restrict s_out = sc.col(Col::kRecSpeed);
  const double* __restrict pos_in = rows.position.data();
  double* __restrict speed = sc.col(Col::kFreeSpeed);  // becomes the rows' speeds
  ws.reconstructed.resize(count);
  int* __restrict rec_rows = ws.reconstructed.data();
  int n_rec = 0;
  for (int q = 0; q < count; ++q) {
    rec_rows[n_rec] = q;
    n_rec += rec_out[q] != 0.0;
  }
  double* __restrict face_flux = ws.face_flux.data();
  int last_face = -1;
  double last_right = 0.0;  // the flux written at last_face
  int group_cell = -1;
  int cells = 0;  // reconstructed cells
  int best = -1;  // row of the cell's reconstruction, -1: none yet
  double best_f = 0.0, best_pos = 0.0, best_left = 0.0, best_right = 0.0, best_speed = 0.0;
  auto flush = [&] {
    if (best < 0) return;
    speed[best] = best_speed;
    // A shared face holds the previous cell's right flux, last_right: taken from the
    // register, not read back from the store just made (the same number; the read waited
    // on that store).
    face_flux[group_cell] = last_face == group_cell ? std::min(last_right, best_left) : best_left;
    face_flux[group_cell + 1] = best_right;
    last_face = group_cell + 1;
    last_right = best_right;
    ++cells;
  };
  for (int k = 0; k < n_rec; ++k) {
    const int q = rec_rows[k];
    const int cell = row_cell[q];
    if (cell != group_cell) {
      flush();
      group_cell = cell;
      best = -1;
    }
    const double f = f_out[q];
    const double pos = pos_in[q];
    const bool take = (best < 0) | (f < best_f) | ((f == best_f) & (pos > best_pos));
    best = take ? q : best;
    best_f = take ? f : best_f;
    best_pos = take ? pos : best_pos;
    best_left = take ? l_out[q] : best_left;
    best_right = take ? r_out[q] : best_right;
    best_speed = take ? s_out[q] : best_speed;
  }
  flush();
  ws.reconstructed_cells += cells;
}

// The AV ODE on the rows (forward Euler with the speeds of the AV pass): dy/dt, y; an AV
// at or past the road's end leaves (written back to d.avs now, with on_road = false, and
// its row removed; the others keep their order).
VSL_KERNEL_FN void MoveRows(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  AvRows& rows = ws.rows;
  const int count = static_cast<int>(rows.size());
  const double* __restrict v = ws.mb.col(MovingBottleneckScratch::kFreeSpeed);
  double* __restrict speed = rows.speed.data();
  double* __restrict pos = rows.position.data();
  const double length = m.length_m;
  bool left = false;
  for (int q = 0; q < count; ++q) {
    const double y = pos[q] + dt * v[q];
    speed[q] = v[q];
    pos[q] = y;
    left |= y >= length;
  }
  if (!left) return;
  int kept = 0;
  for (int q = 0; q < count; ++q) {
    if (pos[q] >= length) {
      AvState& av = d.avs[rows.index[q]];
      av.position_m = pos[q];
      av.speed_mps = speed[q];
      av.on_road = false;
      continue;
    }
    rows.index[kept] = rows.index[q];
    rows.position[kept] = pos[q];
    rows.max_speed[kept] = rows.max_speed[q];
    rows.alpha[kept] = rows.alpha[q];
    rows.speed[kept] = speed[q];
    ++kept;
  }
  rows.Resize(kept);
}

// One step with the AVs in ws.rows (StepKernel without the load and the store).
VSL_KERNEL_FN void StepRows(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  const int n = m.cells;
  ws.face_flux.resize(n + 1);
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
  const bool avs = ws.rows.size() > 0;
  if (avs) AvPass(m, d, dt, up_demand, down_supply, ws);

  // Counters use the state at the start of the step (left Riemann sums in time); the
  // face fluxes are summed by the trapezoid rule (boundary faces count half). Conservative
  // update rho_j -= dt/dx (F_{j+1/2} - F_{j-1/2}).
  const double lam = dt / m.dx;
  double mass = 0.0, faces = 0.0;
  FusedUpdateAndSums(rho, flux, n, lam, &mass, &faces);
  const double mass_dx = mass * m.dx;
  const double face_sum = faces + 0.5 * (flux[0] + flux[n]);

  if (avs) MoveRows(m, d, dt, ws);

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

}  // namespace

VSL_KERNEL_FN void MovingBottlenecksKernel(const RoadModel& m, const RoadData& d, double dt,
                                           double upstream_demand, double downstream_supply,
                                           Workspace& ws) {
  LoadAvRows(d, ws);
  if (ws.rows.size() > 0) AvPass(m, d, dt, upstream_demand, downstream_supply, ws);
  ws.av_speed.assign(d.avs.size(), 0.0);
  const double* speed = ws.mb.col(MovingBottleneckScratch::kFreeSpeed);
  for (std::size_t q = 0; q < ws.rows.size(); ++q) ws.av_speed[ws.rows.index[q]] = speed[q];
}

VSL_KERNEL_FN void StepKernel(const RoadModel& m, RoadData& d, double dt, Workspace& ws) {
  LoadAvRows(d, ws);
  StepRows(m, d, dt, ws);
  StoreAvRows(d, ws);
}

VSL_KERNEL_FN void AdvanceToKernel(const RoadModel& m, RoadData& d, double t_end, Workspace& ws) {
  // The bound holds for the whole call: static gamma does not change, dynamic zones stay
  // below their speed limit, and an AV's effective V never exceeds its cell's gamma.
  const double dt_max = StableDtKernel(m, d);
  // The AVs stay rows from the first step to the last (nothing else reads them meanwhile).
  LoadAvRows(d, ws);
  while (d.t < t_end) {
    const double remaining = t_end - d.t;
    // The last step is shortened to land on t_end; a step within round-off of the
    // remainder is taken as the last one so no sliver step is left.
    if (remaining <= dt_max * (1.0 + 1e-12)) {
      StepRows(m, d, remaining, ws);
      d.t = t_end;
      break;
    }
    StepRows(m, d, dt_max, ws);
  }
  StoreAvRows(d, ws);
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
