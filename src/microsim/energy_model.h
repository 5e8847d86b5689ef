// Fuel models of the microsimulation's MPG (metrics.h).
//
//   "hbefa3"       SUMO's own emission model of the vType (HBEFA 3, libsumo
//                  Vehicle::getFuelConsumption): the default, and the model of every
//                  figure before issue 25.
//   "pfm2019rav4"  the polynomial fit model of a 2019 Toyota RAV4 (gasoline) that the
//                  paper's authors' trajectory simulator uses for the paper's MPG (CIRCLES
//                  energy team's "PFM2019RAV4"; coefficients as published in the CLEAR
//                  repository's trajectory/env/energy_models.py, version 2.0, mass 1717 kg):
//                    f = C0 + C1 v + C2 v^2 + C3 v^3 + p0 a + p1 a v + p2 a v^2
//                        + q0 max(a, 0)^2 + q1 max(a, 0)^2 v + z0 theta + z1 theta v  (g/s)
//                    f = max(f, beta0) for v <= vc, max(f, 0) above vc
//                  (speed v in m/s, acceleration a in m/s^2, grade theta = 0 here), and
//                  1 g/s of gasoline = 1.268 US gal/h (their GRAMS_PER_SEC_TO_GALS_PER_HOUR).
//                  The acceleration of a vehicle-step is (v_end - v_start) / dt (0 at the
//                  vehicle's first step).
// MPG levels are not comparable across the two models (../shared/notes/
// paper_simulator_anchor.md): the paper's 45.16 mpg is a PFM2019RAV4 figure.
#ifndef VSL_SRC_MICROSIM_ENERGY_MODEL_H_
#define VSL_SRC_MICROSIM_ENERGY_MODEL_H_

#include <string>

namespace vsl::microsim {

enum class EnergyModel { kHbefa3 = 0, kPfm2019Rav4 = 1 };
const char* EnergyModelName(EnergyModel m);  // "hbefa3" / "pfm2019rav4"
bool ParseEnergyModel(const std::string& name, EnergyModel* m);

// PFM2019RAV4's fuel rate (g/s) at speed v (m/s), acceleration a (m/s^2) and grade theta
// (rad-like slope, 0 on a flat road), header comment.
double Pfm2019Rav4FuelGramsPerSecond(double v_mps, double a_mps2, double grade = 0.0);
// Their conversion of gasoline g/s to US gal/h.
inline constexpr double kPfmGallonsPerHourPerGramPerSecond = 1.268;

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_ENERGY_MODEL_H_
