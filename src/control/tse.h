// The control layer's inputs (DESIGN.md section 8): one TSE snapshot of INRIX-like segment
// speeds and the controlled vehicles' pings. The deployed planner reads them from CSV
// (src/planner/tse_io.h); the RL environment and the microsimulation build them from their
// own simulated measurements, so that all three feed the same pipeline (pipeline.h).
#ifndef VSL_SRC_CONTROL_TSE_H_
#define VSL_SRC_CONTROL_TSE_H_

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace vsl::control {

// One TSE update: segment centres x_j (strictly increasing) and average segment speeds v_j
// (paper, eq. E:inrix_seg), measured at time_s (Unix s in the field; episode s in the env).
struct TseSnapshot {
  double time_s = 0.0;
  std::vector<double> position_m;
  std::vector<double> speed_mps;
  // Where the snapshot came from, for messages: "<file>:<line>: row <r>" of its first row.
  std::string source;
};

// A controlled vehicle's identity in pings: the 64-bit FNV-1a hash (Fowler, Noll, Vo) of
// its id string. Fusion groups pings by (lane, key) and orders the groups by (lane, key), the
// order the string ids gave (lane, hash, string), with integer compares and without a string
// per ping (issue 29). Two ids are one vehicle exactly when their keys are equal: where string
// ids enter (the ping CSV reader, src/planner/tse_io.h, and the microsim loop) a
// VehicleKeyRegistry refuses two ids with one key, and the env's decimal ids 0 .. 10^7 - 1
// have distinct keys (checked exhaustively once; tests/control/tse_test.cc checks 0 .. 2^20),
// so neither changes a group or the order. Trivially copyable, so that a ping window moves
// as plain memory.
class VehicleKey {
 public:
  VehicleKey() = default;
  // Implicit: every ping source with string ids converts as it assigns.
  VehicleKey(std::string_view id) : value_(Hash(id)) {}  // NOLINT(runtime/explicit)
  VehicleKey(const std::string& id) : VehicleKey(std::string_view(id)) {}  // NOLINT
  VehicleKey(const char* id) : VehicleKey(std::string_view(id)) {}         // NOLINT
  // The key of the decimal id std::to_string(id), without making the string.
  static VehicleKey OfNumber(int64_t id);
  uint64_t value() const { return value_; }
  friend bool operator==(VehicleKey a, VehicleKey b) { return a.value_ == b.value_; }
  friend bool operator!=(VehicleKey a, VehicleKey b) { return a.value_ != b.value_; }

 private:
  static uint64_t Hash(std::string_view s) {
    uint64_t h = 0xcbf29ce484222325ull;
    for (unsigned char c : s) {
      h ^= c;
      h *= 0x100000001b3ull;
    }
    return h;
  }
  uint64_t value_ = Hash({});
};

// The first id seen with each key, so that two ids sharing one (which fusion would take for
// one vehicle) are refused where string ids enter. Among n ids the chance is about
// n^2 / 2^65 (3e-12 for 10^4), but such pairs exist: tests/control/tse_test.cc has one,
// found by a parallel collision search (van Oorschot and Wiener 1999).
class VehicleKeyRegistry {
 public:
  struct Entry {
    std::string id;
    std::size_t where = 0;  // the caller's label of its first occurrence (e.g. a row)
  };
  // Sets *key to id's key. Returns the entry of an earlier, different id with the same key,
  // else nullptr (a new id is remembered with `where`).
  const Entry* Add(std::string_view id, std::size_t where, VehicleKey* key);
  void Clear() { first_.clear(); }

 private:
  std::unordered_map<uint64_t, Entry> first_;
};

// One controlled-vehicle observation (paper, "Fusion Module"). lane is the lane label
// (ControlOptions::lane_nums, the plan's lane_num).
struct Ping {
  VehicleKey vehicle_id;
  double time_s = 0.0;
  double position_m = 0.0;
  int lane = 0;
  double speed_mps = 0.0;
  // Space gap to the leader (m, bumper to bumper, the AV's radar; issue 27's density
  // channel); NaN: not reported (older ping files, no leader in radar range).
  double gap_m = std::numeric_limits<double>::quiet_NaN();
};

// Staleness: throws vsl::InputError naming snapshot.source, column time_s, the age and
// planner.max_snapshot_age_s when now - time_s > max_snapshot_age_s (0 disables).
void CheckFresh(const TseSnapshot& latest, double now, double max_snapshot_age_s);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_TSE_H_
