// HDF5 output (DESIGN.md section 6): a thin, exception-safe wrapper over the HDF5 C++ API
// (H5Cpp.h stays out of this header), plus the field record that `vsl simulate` writes at
// the root and `vsl evaluate` writes once per episode group (/episode_0/...).
//
// Every failure is a std::runtime_error naming the file and object (HDF5's own exceptions
// do not derive from std::exception and its error stack printing is switched off). Write
// through AtomicOutput: create the H5File on temp_path(), Close() it, then Commit().
#ifndef VSL_SRC_IO_HDF5_IO_H_
#define VSL_SRC_IO_HDF5_IO_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "src/model/road.h"

namespace vsl::io {

// A numeric dataset read back as doubles, row-major, with its shape.
struct H5Dataset {
  std::vector<double> data;
  std::vector<size_t> dims;
};

// A compound dataset of double columns (e.g. evaluate's per-episode summary table).
struct H5Table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;  // rows[i].size() == columns.size()
};

class H5File {
 public:
  // Creates path (truncating an existing file) for writing.
  static H5File Create(const std::string& path);
  // Opens an existing file read-only.
  static H5File Open(const std::string& path);
  H5File(H5File&&) noexcept;
  H5File& operator=(H5File&&) noexcept;
  ~H5File();

  // Paths are absolute ("/av/position") or relative to the root; missing parent groups are
  // created by every Write*. CreateGroup also creates intermediate groups; existing is fine.
  void CreateGroup(const std::string& path);
  bool Exists(const std::string& path) const;

  // Datasets carry a string attribute "unit" (omitted when unit is empty).
  void WriteDataset1D(const std::string& path, const std::vector<double>& data,
                      const std::string& unit);
  // data is row-major, data.size() == rows * cols (rows or cols may be 0).
  void WriteDataset2D(const std::string& path, const std::vector<double>& data, size_t rows,
                      size_t cols, const std::string& unit);
  void WriteInt64Dataset1D(const std::string& path, const std::vector<int64_t>& data,
                           const std::string& unit);
  void WriteTable(const std::string& path, const H5Table& table);
  // N-dimensional row-major datasets in compact file types (float32, uint8, int32), for
  // large data such as the TSE datasets; product(dims) must equal data.size().
  void WriteFloat32Dataset(const std::string& path, const std::vector<float>& data,
                           const std::vector<size_t>& dims, const std::string& unit);
  void WriteUint8Dataset(const std::string& path, const std::vector<uint8_t>& data,
                         const std::vector<size_t>& dims, const std::string& unit);
  void WriteInt32Dataset(const std::string& path, const std::vector<int32_t>& data,
                         const std::vector<size_t>& dims, const std::string& unit);

  // Attributes on an existing object ("/" = root). Strings are variable length, so long
  // texts (the effective config) fit.
  void WriteStringAttr(const std::string& object_path, const std::string& name,
                       const std::string& value);
  void WriteDoubleAttr(const std::string& object_path, const std::string& name, double value);
  void WriteInt64Attr(const std::string& object_path, const std::string& name, int64_t value);

  H5Dataset ReadDataset(const std::string& path) const;  // numeric data converted to double
  H5Table ReadTable(const std::string& path) const;
  std::string ReadStringAttr(const std::string& object_path, const std::string& name) const;
  double ReadDoubleAttr(const std::string& object_path, const std::string& name) const;

  // Flushes and closes; further calls throw. Errors on close are reported (the destructor
  // closes silently). A Create()d file is built in memory and written to path() here, in
  // one checked write: without Close() nothing is written, and a full disk is an error.
  void Close();
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  H5File(std::string path, std::unique_ptr<Impl> impl);
  Impl& impl() const;
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

// Fields of one road over time, in the layout of DESIGN.md section 6.
struct FieldRecord {
  int cells = 0;
  int avs = 0;
  std::vector<double> x;            // (cells,) m, cell centres
  std::vector<double> t;            // (frames,) s
  std::vector<double> density;      // (frames, cells) veh/m
  std::vector<double> speed;        // (frames, cells) m/s, v(gamma(t), rho) with dynamic zones
  std::vector<double> av_position;  // (frames, avs) m, NaN when not on the road
  std::vector<double> av_speed;     // (frames, avs) m/s, NaN when not on the road
  std::vector<double> inflow;       // (frames,) veh, cumulative, entered the road
  std::vector<double> outflow;      // (frames,) veh, cumulative, left the road
  std::vector<double> queue;        // (frames,) veh, current upstream point queue

  // Sets cells, avs and x from the model; clears the frames.
  void Init(const model::RoadModel& m, int n_avs);
  // Appends one frame at d.t. AV column = AvState::id when in [0, avs), else its index.
  void Append(const model::RoadModel& m, const model::RoadData& d);
  int frames() const { return static_cast<int>(t.size()); }
};

// Root attribute "units" written by WriteRootAttributes.
extern const char kUnitsAttr[];

// Writes /x, /t, /density, /speed, /av/position, /av/speed, /counts/{inflow,outflow,queue}
// under group ("" or "/" = root, "/episode_0" = an evaluate episode).
void WriteFieldRecord(H5File& f, const std::string& group, const FieldRecord& r);
// Reads what WriteFieldRecord wrote (tests, post-processing).
FieldRecord ReadFieldRecord(const H5File& f, const std::string& group);
// Root attributes: vsl_version (VSL_VERSION), config (effective TOML text), units.
void WriteRootAttributes(H5File& f, const std::string& config_toml);

}  // namespace vsl::io

#endif  // VSL_SRC_IO_HDF5_IO_H_
