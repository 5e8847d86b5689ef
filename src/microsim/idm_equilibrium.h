// The homogeneous equilibrium of the Intelligent Driver Model (Treiber, Hennecke & Helbing,
// Phys. Rev. E 62, 2000; Treiber & Kesting, "Traffic Flow Dynamics", 2013, eq. 11.22): a
// lane of identical IDM drivers at speed v keeps the bumper gap
//   s_e(v) = (s0 + v T) / sqrt(1 - (v / v0)^delta),        0 <= v < v0,
// so that it fills the lane at the density
//   k(v) = 1 / (s_e(v) + l)                                  (veh/m, l = vehicle length).
// k falls strictly from the jam density k(0) = 1 / (s0 + l) to 0 as v -> v0. Its inverse
// v_e(k) (the equilibrium speed at density k) is the speed of the authors' bottleneck law
// (zone_law.h, "idm_equilibrium"; ../shared/notes/paper_simulator_anchor.md):
//   v_e(k) = v0 for k <= 0, 0 for k >= 1 / (s0 + l), else the unique v with k(v) = k,
// computed by bisection on [0, v0] to the last bit (no fit, no table).
#ifndef VSL_SRC_MICROSIM_IDM_EQUILIBRIUM_H_
#define VSL_SRC_MICROSIM_IDM_EQUILIBRIUM_H_

#include <string>

namespace vsl::microsim {

struct IdmEquilibrium {
  double desired_speed_mps = 33.0;  // v0
  double time_headway_s = 1.0;      // T
  double min_gap_m = 2.0;           // s0
  double length_m = 4.0;            // l
  double delta = 4.0;               // acceleration exponent

  // vsl::InputError naming `prefix`.<key> (v0, T, l, delta > 0; s0 >= 0; s0 + l > 0).
  void Validate(const std::string& prefix) const;
  // k(v) (veh/m); 0 at v >= v0, the jam density 1 / (s0 + l) at v <= 0.
  double DensityAt(double v_mps) const;
  // v_e(k) (m/s), the inverse of DensityAt on (0, jam density).
  double SpeedAt(double k_veh_per_m) const;
  double JamDensity() const { return 1.0 / (min_gap_m + length_m); }
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_IDM_EQUILIBRIUM_H_
