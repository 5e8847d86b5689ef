// Helpers shared by the model tests: build a road from a few numbers and compare a run
// against an exact self-similar solution.
#ifndef VSL_TESTS_MODEL_TEST_UTIL_H_
#define VSL_TESTS_MODEL_TEST_UTIL_H_

#include <cmath>
#include <functional>
#include <vector>

#include "src/model/road.h"
#include "src/model/time_stepper.h"

namespace vsl::model::testing {

struct RiemannRun {
  double length_m = 1.0;
  int cells = 200;
  double x0 = 0.5;  // position of the initial jump (and of the AV, if any)
  double rho_l = 0.0, rho_r = 0.0;
  double gamma_l = 1.0, gamma_r = 1.0;
  double rho_max = 1.0;
  double t_end = 0.2;
  double cfl = 0.9;
  bool with_av = false;
  double av_speed = 0.3;
  double alpha = 0.6;
  AvLaw law = AvLaw::kAlpha;  // kCarFollowing: jam_spacing_m and time_headway_s below
  double jam_spacing_m = 7.0;
  double time_headway_s = 1.2;
};

struct RiemannResult {
  double l1 = 0.0;      // integral of |rho - exact|
  double rel_l1 = 0.0;  // l1 / integral of |exact|
  double av_position = 0.0;
  double av_speed = 0.0;
  RoadData data;
};

inline RiemannResult RunRiemann(const RiemannRun& r, const std::function<double(double)>& exact) {
  RoadSpec spec;
  spec.length_m = r.length_m;
  spec.cells = r.cells;
  spec.rho_max_veh_per_m = r.rho_max;
  spec.speed_limit_mps = r.gamma_l;
  spec.cfl = r.cfl;
  if (r.gamma_r != r.gamma_l) {
    ZoneSpec z;
    z.start_m = r.x0;
    z.end_m = r.length_m;
    z.speed_limit_mps = r.gamma_r;
    spec.zones.push_back(z);
  }
  const RoadModel m = BuildRoadModel(spec);
  std::vector<double> rho0(m.cells);
  for (int j = 0; j < m.cells; ++j) rho0[j] = m.CellCentre(j) < r.x0 ? r.rho_l : r.rho_r;
  RoadData d = InitRoadData(m, rho0);
  if (r.with_av) {
    AvState av;
    av.position_m = r.x0;
    av.max_speed_mps = r.av_speed;
    av.alpha = r.alpha;
    av.law = r.law;
    av.jam_spacing_m = r.jam_spacing_m;
    av.time_headway_s = r.time_headway_s;
    d.avs.push_back(av);
  }
  Workspace ws;
  AdvanceTo(m, d, r.t_end, ws);
  RiemannResult out;
  double norm = 0.0;
  for (int j = 0; j < m.cells; ++j) {
    const double e = exact((m.CellCentre(j) - r.x0) / r.t_end);
    out.l1 += std::abs(d.rho[j] - e) * m.dx;
    norm += std::abs(e) * m.dx;
  }
  out.rel_l1 = out.l1 / norm;
  if (r.with_av) {
    out.av_position = d.avs[0].position_m;
    out.av_speed = d.avs[0].speed_mps;
  }
  out.data = std::move(d);
  return out;
}

}  // namespace vsl::model::testing

#endif  // VSL_TESTS_MODEL_TEST_UTIL_H_
