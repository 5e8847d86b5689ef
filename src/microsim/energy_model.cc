#include "src/microsim/energy_model.h"

#include <algorithm>

namespace vsl::microsim {
namespace {

// PFM2019RAV4, version 2.0 (header comment).
constexpr double kBeta0 = 0.013111753095302022;
constexpr double kVc = 5.98;
constexpr double kC0 = 0.14631964767035743;
constexpr double kC1 = 0.012179045946260292;
constexpr double kC2 = 0.0;
constexpr double kC3 = 2.7432588728174234e-05;
constexpr double kP0 = 0.04553801347643801;
constexpr double kP1 = 0.047436831067050676;
constexpr double kP2 = 0.0018022443124799303;
constexpr double kQ0 = 0.0;
constexpr double kQ1 = 0.02609037187916979;
constexpr double kZ0 = 1.4940081773441736;
constexpr double kZ1 = 1.2718495543500672;

}  // namespace

const char* EnergyModelName(EnergyModel m) {
  return m == EnergyModel::kPfm2019Rav4 ? "pfm2019rav4" : "hbefa3";
}

bool ParseEnergyModel(const std::string& name, EnergyModel* m) {
  if (name == "hbefa3") {
    *m = EnergyModel::kHbefa3;
    return true;
  }
  if (name == "pfm2019rav4") {
    *m = EnergyModel::kPfm2019Rav4;
    return true;
  }
  return false;
}

double Pfm2019Rav4FuelGramsPerSecond(double v, double a, double grade) {
  const double ap = std::max(a, 0.0);
  const double f = kC0 + kC1 * v + kC2 * v * v + kC3 * v * v * v + kP0 * a + kP1 * a * v +
                   kP2 * a * v * v + kQ0 * ap * ap + kQ1 * ap * ap * v + kZ0 * grade +
                   kZ1 * grade * v;
  const double floor = v <= kVc ? kBeta0 : 0.0;
  return std::max(f, floor);
}

}  // namespace vsl::microsim
