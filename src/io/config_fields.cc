#include "src/io/config_fields.h"

#include <cmath>

namespace vsl::io {

bool Bound::Holds(double v) const {
  if (any) return true;
  if (finite && !std::isfinite(v)) return false;
  if (std::isnan(v)) return false;
  if (has_lo && !(lo_open ? v > lo : v >= lo)) return false;
  if (has_hi && !(hi_open ? v < hi : v <= hi)) return false;
  return true;
}

Bound Unbounded() { return Bound{}; }

namespace internal {

std::string NameList(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) out += i + 1 == names.size() ? " or " : ", ";
    out += "\"" + names[i] + "\"";
  }
  return out;
}

}  // namespace internal

namespace {

Bound Range(char open, double lo, double hi, char close, const char* verb) {
  const std::string message =
      std::string("must ") + verb + " " + open + FormatValue(lo) + ", " + FormatValue(hi) + close;
  return Bound{false, lo, hi, true, true, open == '(', close == ')', false, message};
}

// x < v (open) or x <= v, v finite.
Bound Lower(double x, bool open, const std::string& message) {
  return Bound{false, x, 0.0, true, false, open, false, true, message};
}

}  // namespace

Bound InRange(double lo, double hi) { return Range('[', lo, hi, ']', "be in"); }
Bound LiesIn(char open, double lo, double hi, char close) {
  return Range(open, lo, hi, close, "lie in");
}
Bound Above(double x) { return Lower(x, true, "must be > " + FormatValue(x)); }
Bound AtLeast(double x) { return Lower(x, false, "must be >= " + FormatValue(x)); }
Bound FiniteAbove(double x) { return Lower(x, true, "must be finite and > " + FormatValue(x)); }

}  // namespace vsl::io
