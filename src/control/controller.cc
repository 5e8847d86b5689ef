#include "src/control/controller.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "src/util/input_error.h"

namespace vsl::control {

std::string ConstantName(double rho_b) {
  return rho_b == 0.0 ? std::string(kConstantOffName) : "constant:" + FormatValue(rho_b);
}

std::string ControllerSpec::tag() const {
  std::string s = name;
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
  return s;
}

ControllerSpec ParseController(const std::string& text, const std::string& what) {
  ControllerSpec s;
  s.name = text;
  if (text == "none") return s;
  if (text == "sweep") {
    s.kind = ControllerKind::kSweep;
    return s;
  }
  if (text == "policy") {
    s.kind = ControllerKind::kPolicy;
    return s;
  }
  if (text == "mpc") {
    s.kind = ControllerKind::kMpc;
    return s;
  }
  if (text == kConstantOffName) {
    s.kind = ControllerKind::kConstant;
    s.rho_b = 0.0;
    return s;
  }
  const std::string prefix = "constant:";
  if (text.compare(0, prefix.size(), prefix) == 0) {
    const std::string num = text.substr(prefix.size());
    char* end = nullptr;
    const double v = std::strtod(num.c_str(), &end);
    if (num.empty() || end == nullptr || *end != '\0' || !std::isfinite(v) || !(v > 0.0))
      throw InputError(what + ": controller '" + text +
                       "': constant:<rho_b> needs a finite rho_b > 0 (veh/m), or constant:off");
    s.kind = ControllerKind::kConstant;
    s.rho_b = v;
    s.name = ConstantName(v);
    return s;
  }
  throw InputError(what + ": unknown controller '" + text +
                   "' (expected none, constant:<rho_b>, constant:off, sweep, policy or mpc)");
}

std::vector<ControllerSpec> ParseControllers(const std::vector<std::string>& texts,
                                             const std::string& what) {
  std::vector<ControllerSpec> out;
  for (const std::string& t : texts) {
    ControllerSpec c = ParseController(t, what);
    for (const ControllerSpec& e : out)
      if (e.name == c.name) throw InputError(what + ": controller '" + t + "' given twice");
    out.push_back(c);
  }
  return out;
}

std::vector<ControllerSpec> ExpandSweep(const ControllerSpec& spec, double lo, double hi,
                                        int points, const std::string& points_key, bool with_off) {
  if (spec.kind != ControllerKind::kSweep) return {spec};
  if (points < 2)
    throw InputError(points_key + ": value " + std::to_string(points) + " must be >= 2");
  if (!(std::isfinite(lo) && std::isfinite(hi) && lo > 0.0 && hi > lo))
    throw InputError("sweep: need 0 < rho_b_min < rho_b_max, got [" + FormatValue(lo) + ", " +
                     FormatValue(hi) + "]");
  std::vector<ControllerSpec> out;
  for (int k = 0; k < points; ++k) {
    ControllerSpec c;
    c.kind = ControllerKind::kConstant;
    // Rounded to 6 digits, so that the name ("constant:0.16") is the value that runs.
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.6g", lo + (hi - lo) * k / (points - 1));
    c.rho_b = std::strtod(buf, nullptr);
    c.name = ConstantName(c.rho_b);
    out.push_back(c);
  }
  if (with_off) out.push_back(ParseController(kConstantOffName, points_key));
  return out;
}

void CheckConstantInBounds(const ControllerSpec& spec, double lo, double hi,
                           const std::string& bounds_key) {
  if (spec.kind != ControllerKind::kConstant || spec.off()) return;
  if (spec.rho_b < lo || spec.rho_b > hi)
    throw InputError(spec.name + ": rho_b outside the action bounds [" + FormatValue(lo) + ", " +
                     FormatValue(hi) + "] (" + bounds_key + ")");
}

}  // namespace vsl::control
