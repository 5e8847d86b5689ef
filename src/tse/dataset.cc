#include "src/tse/dataset.h"

#include <H5Cpp.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "src/io/hdf5_io.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

#ifndef VSL_VERSION
#define VSL_VERSION "unknown"
#endif

namespace vsl::tse {
namespace {

constexpr char kUnits[] =
    "segment_position_m m (segment centres); speed_mps m/s (N, H, S), oldest snapshot first; "
    "time_of_day_s s after local midnight of the newest snapshot; frontier 0/1 (N, S) at "
    "newest + horizon_s; target_speed_mps m/s (N, S) at newest + horizon_s; day id (N,)";

[[noreturn]] void Bad(const std::string& what, const std::string& field, const std::string& msg) {
  throw InputError(what + ": " + field + ": " + msg);
}

// Ratio a / b when it is an integer to 1e-9 relative, else -1.
int64_t IntRatio(double a, double b) {
  const double r = a / b;
  const double k = std::round(r);
  return std::abs(r - k) <= 1e-9 * std::max(1.0, std::abs(r)) ? static_cast<int64_t>(k) : -1;
}

// ---------------------------------------------------------------------------------------
// Writing.

// Reading: every failure names the file and the field.

struct Reader {
  const std::string& path;
  H5::H5File& f;

  bool Has(const char* name) const { return H5Lexists(f.getId(), name, H5P_DEFAULT) > 0; }

  // Opens a numeric dataset of the given rank; returns its dims.
  H5::DataSet Open(const char* name, int rank, std::vector<hsize_t>* dims) const {
    if (!Has(name)) Bad(path, std::string("dataset '") + name + "'", "missing");
    if (f.childObjType(name) != H5O_TYPE_DATASET)
      Bad(path, std::string("dataset '") + name + "'", "is not a dataset");
    H5::DataSet ds = f.openDataSet(name);
    const H5T_class_t cls = ds.getTypeClass();
    if (cls != H5T_INTEGER && cls != H5T_FLOAT)
      Bad(path, std::string("dataset '") + name + "'", "must be numeric (integer or float)");
    H5::DataSpace sp = ds.getSpace();
    const int nd = sp.getSimpleExtentNdims();
    if (nd != rank) {
      std::ostringstream os;
      os << "must have rank " << rank << ", has rank " << nd;
      Bad(path, std::string("dataset '") + name + "'", os.str());
    }
    dims->assign(static_cast<std::size_t>(rank), 0);
    if (rank > 0) sp.getSimpleExtentDims(dims->data());
    return ds;
  }

  template <typename T>
  std::vector<T> Read(const char* name, const std::vector<hsize_t>& want,
                      const H5::PredType& mem_type) const {
    std::vector<hsize_t> dims;
    H5::DataSet ds = Open(name, static_cast<int>(want.size()), &dims);
    if (dims != want) {
      std::ostringstream os;
      os << "shape (";
      for (std::size_t i = 0; i < dims.size(); ++i) os << (i ? ", " : "") << dims[i];
      os << ") does not match the expected (";
      for (std::size_t i = 0; i < want.size(); ++i) os << (i ? ", " : "") << want[i];
      os << ")";
      Bad(path, std::string("dataset '") + name + "'", os.str());
    }
    std::size_t n = 1;
    for (hsize_t d : dims) n *= static_cast<std::size_t>(d);
    std::vector<T> v(n);
    if (n > 0) ds.read(v.data(), mem_type);
    return v;
  }

  H5::Attribute Attr(const char* name) const {
    if (!f.attrExists(name)) Bad(path, std::string("attribute '") + name + "'", "missing");
    return f.openAttribute(name);
  }
  double Double(const char* name) const {
    H5::Attribute a = Attr(name);
    const H5T_class_t cls = a.getTypeClass();
    if ((cls != H5T_FLOAT && cls != H5T_INTEGER) || a.getSpace().getSimpleExtentNpoints() != 1)
      Bad(path, std::string("attribute '") + name + "'", "must be a numeric scalar");
    double v = 0.0;
    a.read(H5::PredType::NATIVE_DOUBLE, &v);
    if (!std::isfinite(v)) Bad(path, std::string("attribute '") + name + "'", "is not finite");
    return v;
  }
  int64_t Int(const char* name) const {
    const double v = Double(name);
    if (v != std::round(v) || std::abs(v) > 1e12)
      Bad(path, std::string("attribute '") + name + "'",
          "must be an integer, got " + FormatValue(v));
    return static_cast<int64_t>(v);
  }
  std::string String(const char* name, bool required) const {
    if (!required && !f.attrExists(name)) return "";
    H5::Attribute a = Attr(name);
    if (a.getTypeClass() != H5T_STRING)
      Bad(path, std::string("attribute '") + name + "'", "must be a string");
    std::string s;
    a.read(a.getStrType(), s);
    return s;
  }
};

}  // namespace

design::FrontierOptions TseDataset::frontier_options() const {
  design::FrontierOptions o;
  o.congested_speed_mps = congested_speed_mps;
  o.min_speed_drop_mps = min_speed_drop_mps;
  return o;
}

void TseDataset::Validate(const std::string& what) const {
  const std::size_t s = segments();
  if (s < 2) Bad(what, "dataset '/segment_position_m'", "needs at least 2 segments");
  for (std::size_t j = 0; j < s; ++j) {
    if (!std::isfinite(segment_position_m[j]) ||
        (j > 0 && !(segment_position_m[j] > segment_position_m[j - 1])))
      Bad(what, "dataset '/segment_position_m'",
          "must be finite and strictly increasing, entry " + std::to_string(j) + " = " +
              FormatValue(segment_position_m[j]));
  }
  if (history_steps < 1) Bad(what, "attribute 'history_steps'", "must be >= 1");
  if (!(std::isfinite(step_s) && step_s > 0.0)) Bad(what, "attribute 'step_s'", "must be > 0");
  if (!(std::isfinite(horizon_s) && horizon_s > 0.0))
    Bad(what, "attribute 'horizon_s'", "must be > 0");
  if (!(std::isfinite(congested_speed_mps) && congested_speed_mps > 0.0))
    Bad(what, "attribute 'congested_speed_mps'", "must be > 0");
  if (!(std::isfinite(min_speed_drop_mps) && min_speed_drop_mps > 0.0))
    Bad(what, "attribute 'min_speed_drop_mps'", "must be > 0");
  const std::size_t n = samples();
  const std::size_t h = static_cast<std::size_t>(history_steps);
  if (speed_mps.size() != n * h * s) Bad(what, "dataset '/speed_mps'", "size mismatch");
  if (frontier.size() != n * s) Bad(what, "dataset '/frontier'", "size mismatch");
  if (target_speed_mps.size() != n * s) Bad(what, "dataset '/target_speed_mps'", "size mismatch");
  if (day.size() != n) Bad(what, "dataset '/day'", "size mismatch");
  auto check_speeds = [&](const std::vector<float>& v, const char* field, std::size_t row) {
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i]) || v[i] < 0.0f || v[i] > 200.0f) {
        std::ostringstream os;
        os << "speeds must be finite in [0, 200] m/s, got " << v[i] << " in sample " << i / row;
        Bad(what, field, os.str());
      }
    }
  };
  check_speeds(speed_mps, "dataset '/speed_mps'", h * s);
  check_speeds(target_speed_mps, "dataset '/target_speed_mps'", s);
  for (std::size_t i = 0; i < n; ++i) {
    if (!(time_of_day_s[i] >= 0.0 && time_of_day_s[i] < kSecondsPerDay))
      Bad(what, "dataset '/time_of_day_s'",
          "must lie in [0, 86400) s, got " + FormatValue(time_of_day_s[i]) + " in sample " +
              std::to_string(i));
  }
  for (std::size_t i = 0; i < frontier.size(); ++i) {
    if (frontier[i] > 1)
      Bad(what, "dataset '/frontier'",
          "labels must be 0 or 1, got " + std::to_string(frontier[i]) + " in sample " +
              std::to_string(i / s));
  }
}

void TseDataset::Append(const TseDataset& o) {
  if (o.segment_position_m != segment_position_m || o.history_steps != history_steps ||
      o.step_s != step_s || o.horizon_s != horizon_s)
    throw InputError("tse dataset: cannot append samples of another layout");
  speed_mps.insert(speed_mps.end(), o.speed_mps.begin(), o.speed_mps.end());
  time_of_day_s.insert(time_of_day_s.end(), o.time_of_day_s.begin(), o.time_of_day_s.end());
  frontier.insert(frontier.end(), o.frontier.begin(), o.frontier.end());
  target_speed_mps.insert(target_speed_mps.end(), o.target_speed_mps.begin(),
                          o.target_speed_mps.end());
  day.insert(day.end(), o.day.begin(), o.day.end());
}

std::vector<uint8_t> FrontierVector(const design::FrontierOptions& opts, const double* x,
                                    const double* v, std::size_t n) {
  std::vector<design::Frontier> found;
  design::FindFrontiers(opts, x, v, n, &found);
  std::vector<uint8_t> flags(n, 0);
  for (const design::Frontier& f : found) flags[f.upstream_index] = 1;
  return flags;
}

void AppendDaySamples(const DaySeries& day, TseDataset* out) {
  const std::size_t s = out->segments();
  const std::size_t h = static_cast<std::size_t>(out->history_steps);
  if (s == 0 || h == 0) throw InputError("tse dataset: segments and history_steps must be set");
  const int64_t ahead = IntRatio(out->horizon_s, out->step_s);
  if (ahead < 1)
    throw InputError("tse.horizon_s = " + FormatValue(out->horizon_s) +
                     " must be a positive multiple of tse.step_s = " + FormatValue(out->step_s));
  if (day.speed_mps.size() % s != 0) throw InputError("tse dataset: day series size mismatch");
  const std::size_t frames = day.frames(s);
  const design::FrontierOptions fo = out->frontier_options();
  const double* x = out->segment_position_m.data();
  for (std::size_t k = h - 1; k + static_cast<std::size_t>(ahead) < frames; ++k) {
    for (std::size_t q = k + 1 - h; q <= k; ++q)
      for (std::size_t j = 0; j < s; ++j)
        out->speed_mps.push_back(static_cast<float>(day.speed_mps[q * s + j]));
    const double* target = day.speed_mps.data() + (k + ahead) * s;
    const std::vector<uint8_t> flags = FrontierVector(fo, x, target, s);
    out->frontier.insert(out->frontier.end(), flags.begin(), flags.end());
    for (std::size_t j = 0; j < s; ++j)
      out->target_speed_mps.push_back(static_cast<float>(target[j]));
    const double tod =
        std::fmod(day.time_of_day0_s + static_cast<double>(k) * out->step_s, kSecondsPerDay);
    out->time_of_day_s.push_back(tod < 0.0 ? tod + kSecondsPerDay : tod);
    out->day.push_back(day.day);
  }
}

void WriteTseDataset(const std::string& path, const TseDataset& d) {
  d.Validate(path);
  // Through io::H5File: the file is built in memory and written in one checked write, so a
  // full disk is an error, not a crash inside HDF5 1.10 (src/io/hdf5_io.h).
  util::AtomicOutput out(path);
  io::H5File f = io::H5File::Create(out.temp_path());
  const size_t n = d.samples(), s = d.segments(), h = static_cast<size_t>(d.history_steps);
  f.WriteDataset1D("/segment_position_m", d.segment_position_m, "m");
  f.WriteFloat32Dataset("/speed_mps", d.speed_mps, {n, h, s}, "m/s");
  f.WriteDataset1D("/time_of_day_s", d.time_of_day_s, "s");
  f.WriteUint8Dataset("/frontier", d.frontier, {n, s}, "");
  f.WriteFloat32Dataset("/target_speed_mps", d.target_speed_mps, {n, s}, "m/s");
  f.WriteInt32Dataset("/day", d.day, {n}, "");
  f.WriteStringAttr("/", "format", kDatasetFormat);
  f.WriteInt64Attr("/", "format_version", kDatasetFormatVersion);
  f.WriteDoubleAttr("/", "step_s", d.step_s);
  f.WriteInt64Attr("/", "history_steps", d.history_steps);
  f.WriteDoubleAttr("/", "horizon_s", d.horizon_s);
  f.WriteDoubleAttr("/", "congested_speed_mps", d.congested_speed_mps);
  f.WriteDoubleAttr("/", "min_speed_drop_mps", d.min_speed_drop_mps);
  f.WriteStringAttr("/", "source", d.source);
  f.WriteStringAttr("/", "config", d.config);
  f.WriteStringAttr("/", "units", kUnits);
  f.WriteStringAttr("/", "vsl_version", VSL_VERSION);
  f.Close();
  out.Commit();
}

TseDataset ReadTseDataset(const std::string& path) {
  H5::Exception::dontPrint();
  {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw InputError(path + ": cannot read TSE dataset (no such file)");
  }
  if (H5::H5File::isHdf5(path) <= 0) throw InputError(path + ": not an HDF5 file");
  TseDataset d;
  try {
    H5::H5File f(path, H5F_ACC_RDONLY);
    Reader r{path, f};
    const std::string format = r.String("format", true);
    if (format != kDatasetFormat)
      Bad(path, "attribute 'format'", "is \"" + format + "\", expected \"" + kDatasetFormat + "\"");
    const int64_t version = r.Int("format_version");
    if (version != kDatasetFormatVersion)
      Bad(path, "attribute 'format_version'",
          "is " + std::to_string(version) + ", this build reads " +
              std::to_string(kDatasetFormatVersion));
    d.step_s = r.Double("step_s");
    d.history_steps = r.Int("history_steps");
    d.horizon_s = r.Double("horizon_s");
    d.congested_speed_mps = r.Double("congested_speed_mps");
    d.min_speed_drop_mps = r.Double("min_speed_drop_mps");
    d.source = r.String("source", false);
    d.config = r.String("config", false);
    if (d.history_steps < 1 || d.history_steps > 1000)
      Bad(path, "attribute 'history_steps'", "must be in [1, 1000]");
    std::vector<hsize_t> dims;
    r.Open("/segment_position_m", 1, &dims);
    const hsize_t s = dims[0];
    d.segment_position_m = r.Read<double>("/segment_position_m", {s}, H5::PredType::NATIVE_DOUBLE);
    r.Open("/time_of_day_s", 1, &dims);
    const hsize_t n = dims[0];
    const hsize_t h = static_cast<hsize_t>(d.history_steps);
    d.speed_mps = r.Read<float>("/speed_mps", {n, h, s}, H5::PredType::NATIVE_FLOAT);
    d.time_of_day_s = r.Read<double>("/time_of_day_s", {n}, H5::PredType::NATIVE_DOUBLE);
    // Labels are read as doubles first so that a 0.5 or a 2 is reported, not truncated.
    const std::vector<double> labels =
        r.Read<double>("/frontier", {n, s}, H5::PredType::NATIVE_DOUBLE);
    d.frontier.resize(labels.size());
    for (std::size_t i = 0; i < labels.size(); ++i) {
      if (labels[i] != 0.0 && labels[i] != 1.0)
        Bad(path, "dataset '/frontier'",
            "labels must be 0 or 1, got " + FormatValue(labels[i]) + " in sample " +
                std::to_string(i / s));
      d.frontier[i] = labels[i] != 0.0 ? 1 : 0;
    }
    d.target_speed_mps = r.Read<float>("/target_speed_mps", {n, s}, H5::PredType::NATIVE_FLOAT);
    d.day = r.Read<int32_t>("/day", {n}, H5::PredType::NATIVE_INT32);
  } catch (const H5::Exception& e) {
    throw InputError(path + ": cannot read TSE dataset: " + e.getDetailMsg());
  }
  d.Validate(path);
  return d;
}

}  // namespace vsl::tse
