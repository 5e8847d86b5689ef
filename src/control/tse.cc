#include "src/control/tse.h"

#include <charconv>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::control {

VehicleKey VehicleKey::OfNumber(int64_t id) {
  char digits[24];
  VehicleKey k;
  k.value_ = Hash(
      std::string_view(digits, std::to_chars(digits, digits + sizeof(digits), id).ptr - digits));
  return k;
}

const VehicleKeyRegistry::Entry* VehicleKeyRegistry::Add(std::string_view id, std::size_t where,
                                                         VehicleKey* key) {
  *key = VehicleKey(id);
  const auto [it, fresh] = first_.try_emplace(key->value());
  if (fresh) {
    it->second.id = std::string(id);
    it->second.where = where;
    return nullptr;
  }
  return it->second.id == id ? nullptr : &it->second;
}

void CheckFresh(const TseSnapshot& latest, double now, double max_snapshot_age_s) {
  if (max_snapshot_age_s <= 0.0) return;
  const double age = now - latest.time_s;
  if (age > max_snapshot_age_s) {
    std::ostringstream os;
    os.precision(12);
    os << latest.source
       << ": column 'time_s': stale TSE: the latest snapshot (time_s = " << latest.time_s << ") is "
       << age << " s old at now = " << now
       << ", more than planner.max_snapshot_age_s = " << max_snapshot_age_s;
    throw InputError(os.str());
  }
}

}  // namespace vsl::control
