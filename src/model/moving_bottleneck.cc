// Conservative reconstruction scheme for moving bottlenecks (Chalons, Delle Monache &
// Goatin 2017, Interfaces and Free Boundaries 19); see moving_bottleneck.h.
#include "src/model/moving_bottleneck.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "src/model/flux.h"
#include "src/model/riemann.h"

namespace vsl::model {

int AvCell(const RoadModel& m, double y) {
  const int j = static_cast<int>(std::floor(y / m.dx));
  return std::clamp(j, 0, m.cells - 1);
}

double AvMaxSpeed(const RoadData& d, const AvState& av, int cell) {
  double v = av.max_speed_mps;
  if (!d.target_speed.empty()) v = std::min(v, d.target_speed[cell]);
  return std::max(v, 0.0);  // a negative target means "stop", not "reverse"
}

bool ConstraintActive(double gamma, double rho_max, double alpha, double v, double rho_l,
                      double rho_r) {
  if (!(v < gamma)) return false;  // an AV at or above the speed limit constrains nothing
  const double r = SampleClassicalRiemann(gamma, rho_max, rho_l, rho_r, v);
  return Flux(gamma, rho_max, r) - v * r > ConstraintFlux(gamma, rho_max, alpha, v);
}

CellReconstruction ReconstructAvCell(double gamma, double rho_max, double alpha, double v,
                                     double rho_left, double rho_m, double rho_right,
                                     double demand_left, double supply_right, double dx,
                                     double dt) {
  CellReconstruction c;
  c.av_speed = std::min(v, Speed(gamma, rho_max, rho_m));
  c.active = ConstraintActive(gamma, rho_max, alpha, v, rho_left, rho_right);
  if (!c.active) return c;
  v = std::max(v, 0.0);
  c.rho_hat = RhoHat(gamma, rho_max, alpha, v);
  c.rho_chk = RhoCheck(gamma, rho_max, alpha, v);
  c.d = (rho_m - c.rho_chk) / (c.rho_hat - c.rho_chk);
  if (!(c.d >= 0.0 && c.d <= 1.0)) return c;
  c.reconstructed = true;
  c.av_speed = v;
  c.left_flux = std::min(demand_left, Supply(gamma, rho_max, c.rho_hat));
  const double g_chk = std::min(Demand(gamma, rho_max, c.rho_chk), supply_right);
  const double f_hat = std::min(Flux(gamma, rho_max, c.rho_hat), supply_right);
  const double dt_r = v > 0.0 ? (1.0 - c.d) * dx / v : std::numeric_limits<double>::infinity();
  if (dt_r >= dt) {
    c.right_flux = g_chk;
  } else {
    c.right_flux = (dt_r * g_chk + (dt - dt_r) * f_hat) / dt;
  }
  return c;
}

void ApplyMovingBottlenecks(const RoadModel& m, const RoadData& d, double dt,
                            double upstream_demand, double downstream_supply, Workspace& ws) {
  const int n_av = static_cast<int>(d.avs.size());
  ws.av_speed.resize(n_av);
  ws.av_cell.resize(n_av);
  ws.av_order.clear();
  ws.face_override.clear();
  for (int i = 0; i < n_av; ++i) {
    ws.av_speed[i] = 0.0;
    ws.av_cell[i] = -1;
    if (!d.avs[i].on_road) continue;
    ws.av_cell[i] = AvCell(m, d.avs[i].position_m);
    ws.av_order.push_back(i);  // capacity reserved by the caller: no allocation
  }
  std::sort(ws.av_order.begin(), ws.av_order.end(), [&](int a, int b) {
    return ws.av_cell[a] != ws.av_cell[b] ? ws.av_cell[a] < ws.av_cell[b] : a < b;
  });
  const int n = m.cells;
  const double rho_max = m.rho_max;
  for (size_t k = 0; k < ws.av_order.size();) {
    const int cell = ws.av_cell[ws.av_order[k]];
    size_t e = k;
    while (e < ws.av_order.size() && ws.av_cell[ws.av_order[e]] == cell) ++e;
    const double gamma = d.gamma[cell];
    const double rho_l = d.rho[std::max(cell - 1, 0)];
    const double rho_m = d.rho[cell];
    const double rho_r = d.rho[std::min(cell + 1, n - 1)];
    const double dem_l = cell > 0 ? ws.demand[cell - 1] : upstream_demand;
    const double sup_r = cell + 1 < n ? ws.supply[cell + 1] : downstream_supply;
    int best = -1;
    double best_f = 0.0;
    CellReconstruction best_rec;
    for (size_t q = k; q < e; ++q) {
      const int i = ws.av_order[q];
      const AvState& av = d.avs[i];
      const CellReconstruction rec =
          ReconstructAvCell(gamma, rho_max, av.alpha, AvMaxSpeed(d, av, cell), rho_l, rho_m, rho_r,
                            dem_l, sup_r, m.dx, dt);
      ws.av_speed[i] = rec.reconstructed
                           ? std::min(AvMaxSpeed(d, av, cell), Speed(gamma, rho_max, rho_m))
                           : rec.av_speed;
      if (!rec.reconstructed) continue;
      const double f_hat = Flux(gamma, rho_max, rec.rho_hat);
      const bool better =
          best < 0 || f_hat < best_f || (f_hat == best_f && av.position_m > d.avs[best].position_m);
      if (better) {
        best = i;
        best_f = f_hat;
        best_rec = rec;
      }
    }
    if (best >= 0) {
      ws.av_speed[best] = best_rec.av_speed;
      ws.face_override.emplace_back(cell, best_rec.left_flux);
      ws.face_override.emplace_back(cell + 1, best_rec.right_flux);
    }
    k = e;
  }
  // One flux per face (conservation); adjacent reconstructed cells take the smaller one.
  for (const auto& [face, flux] : ws.face_override) {
    ws.face_flux[face] = std::numeric_limits<double>::infinity();
  }
  for (const auto& [face, flux] : ws.face_override) {
    ws.face_flux[face] = std::min(ws.face_flux[face], flux);
  }
}

}  // namespace vsl::model
