#include "src/planner/tse_io.h"

#include <cmath>
#include <sstream>

#include "src/io/csv.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

double FiniteDouble(const io::CsvDocument& d, std::size_t r, std::size_t c) {
  const double v = d.Double(r, c);
  if (!std::isfinite(v)) d.Fail(r, c, "value " + d.String(r, c) + " is not finite");
  return v;
}

double Speed(const io::CsvDocument& d, std::size_t r, std::size_t c,
             const control::ControlOptions& opts) {
  const double v = FiniteDouble(d, r, c);
  if (v < 0.0) d.Fail(r, c, "speed " + FormatValue(v) + " m/s is negative");
  if (v > opts.max_speed_mps)
    d.Fail(r, c,
           "speed " + FormatValue(v) +
               " m/s exceeds planner.max_speed_mps = " + FormatValue(opts.max_speed_mps));
  return v;
}

TseReadResult FromDocument(const io::CsvDocument& d, const control::ControlOptions& opts) {
  enum { kTime, kPos, kSpeed };
  TseReadResult out;
  out.rows = d.rows();
  if (d.rows() == 0) throw InputError(d.source_name() + ": no data rows (empty TSE)");
  double prev_t = 0.0, prev_x = 0.0;
  std::size_t prev_row = 0;
  for (std::size_t r = 0; r < d.rows(); ++r) {
    const double t = FiniteDouble(d, r, kTime);
    const double x = FiniteDouble(d, r, kPos);
    const double v = Speed(d, r, kSpeed, opts);
    const bool new_snapshot = r == 0 || t != prev_t;
    if (r > 0 && t < prev_t)
      d.Fail(r, kTime,
             "time " + FormatValue(t) + " is earlier than " + FormatValue(prev_t) + " on row " +
                 std::to_string(prev_row + 1) + " (rows must be sorted by time)");
    if (!new_snapshot && !(x > prev_x))
      d.Fail(r, kPos,
             std::string(x == prev_x ? "duplicate" : "unsorted") + " position " + FormatValue(x) +
                 " in the snapshot at time_s = " + FormatValue(t) + " (row " +
                 std::to_string(prev_row + 1) + " has " + FormatValue(prev_x) +
                 "; positions must increase strictly)");
    if (new_snapshot) {
      if (!out.snapshots.empty() && out.snapshots.back().position_m.empty())
        throw InputError(out.snapshots.back().source +
                         ": snapshot at time_s = " + FormatValue(out.snapshots.back().time_s) +
                         " has no segment inside the corridor [planner.start_m, "
                         "planner.end_m]");
      TseSnapshot s;
      s.time_s = t;
      s.source =
          d.source_name() + ":" + std::to_string(d.line(r)) + ": row " + std::to_string(r + 1);
      out.snapshots.push_back(std::move(s));
    }
    prev_t = t;
    prev_x = x;
    prev_row = r;
    if (x < opts.start_m || x > opts.end_m) {
      ++out.ignored_outside;
      continue;
    }
    out.snapshots.back().position_m.push_back(x);
    out.snapshots.back().speed_mps.push_back(v);
  }
  if (out.snapshots.back().position_m.empty())
    throw InputError(out.snapshots.back().source +
                     ": snapshot at time_s = " + FormatValue(out.snapshots.back().time_s) +
                     " has no segment inside the corridor [planner.start_m, planner.end_m]");
  return out;
}

std::vector<Ping> PingsFromDocument(const io::CsvDocument& d, const control::ControlOptions& opts) {
  enum { kId, kTime, kPos, kLane, kSpeed, kGap };
  const bool gaps = d.Has(kGap);
  std::vector<Ping> out;
  out.reserve(d.rows());
  // Two ids with one key (VehicleKey, control/tse.h) would be fused as one vehicle.
  control::VehicleKeyRegistry keys;
  for (std::size_t r = 0; r < d.rows(); ++r) {
    Ping p;
    const std::string& id = d.String(r, kId);
    if (id.empty()) d.Fail(r, kId, "empty vehicle id");
    if (const auto* clash = keys.Add(id, r, &p.vehicle_id))
      d.Fail(r, kId,
             "vehicle ids '" + clash->id + "' (row " + std::to_string(clash->where + 1) +
                 ") and '" + id + "' have the same 64-bit key (FNV-1a); rename one");
    p.time_s = FiniteDouble(d, r, kTime);
    p.position_m = FiniteDouble(d, r, kPos);
    const int64_t lane = d.Int(r, kLane);
    if (lane < 0 || lane > 1000000) d.Fail(r, kLane, "lane " + FormatValue(lane) + " out of range");
    p.lane = static_cast<int>(lane);
    p.speed_mps = Speed(d, r, kSpeed, opts);
    // The density channel's gap (optional column; an empty cell: no leader in range).
    if (gaps && !d.String(r, kGap).empty()) {
      const double g = d.Double(r, kGap);
      if (!std::isfinite(g)) d.Fail(r, kGap, "gap " + d.String(r, kGap) + " is not finite");
      if (g < 0.0) d.Fail(r, kGap, "gap " + FormatValue(g) + " m is negative");
      if (g > opts.max_gap_m)
        d.Fail(r, kGap,
               "gap " + FormatValue(g) + " m exceeds planner.max_gap_m = " +
                   FormatValue(opts.max_gap_m) + " (leave the cell empty for no leader)");
      p.gap_m = g;
    }
    out.push_back(std::move(p));
  }
  return out;
}

const std::vector<std::string>& TseColumns() {
  static const std::vector<std::string> c = {"time_s", "position_m", "speed_mps"};
  return c;
}
const std::vector<std::string>& PingColumns() {
  static const std::vector<std::string> c = {"vehicle_id", "time_s", "position_m", "lane",
                                             "speed_mps"};
  return c;
}

}  // namespace

TseReadResult ReadTseCsv(const std::string& path, const control::ControlOptions& opts) {
  return FromDocument(io::CsvDocument::Load(path, TseColumns()), opts);
}
TseReadResult ParseTseCsv(const std::string& text, const std::string& source_name,
                          const control::ControlOptions& opts) {
  return FromDocument(io::CsvDocument::Parse(text, source_name, TseColumns()), opts);
}

std::vector<Ping> ReadPingsCsv(const std::string& path, const control::ControlOptions& opts) {
  return PingsFromDocument(io::CsvDocument::Load(path, PingColumns(), {"gap_m"}), opts);
}
std::vector<Ping> ParsePingsCsv(const std::string& text, const std::string& source_name,
                                const control::ControlOptions& opts) {
  return PingsFromDocument(io::CsvDocument::Parse(text, source_name, PingColumns(), {"gap_m"}),
                           opts);
}

}  // namespace vsl::planner
