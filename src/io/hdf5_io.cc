#include "src/io/hdf5_io.h"

#include <H5Cpp.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include "src/model/flux.h"

#ifndef VSL_VERSION
#error "VSL_VERSION must be defined (CMake sets it for vsl_io)"
#endif

namespace vsl::io {

const char kUnitsAttr[] =
    "SI: x m (cell centres), t s, density veh/m, speed m/s, av/position m (NaN off road), "
    "av/speed m/s, counts/inflow veh (cumulative, entered the road), counts/outflow veh "
    "(cumulative, left the road), counts/queue veh (upstream point queue)";

namespace {

// "a/b/" -> "/a/b"; "" and "/" -> "/".
std::string Normalize(const std::string& p) {
  std::string out = "/";
  std::string cur;
  auto flush = [&] {
    if (cur.empty()) return;
    if (out.size() > 1) out += '/';
    out += cur;
    cur.clear();
  };
  for (char c : p) {
    if (c == '/')
      flush();
    else
      cur += c;
  }
  flush();
  return out;
}

std::string Join(const std::string& group, const std::string& name) {
  return Normalize(group + "/" + name);
}

// Runs f, turning HDF5's exceptions (not std::exception) into std::runtime_error.
template <typename F>
auto Guard(const std::string& file, const std::string& what, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const H5::Exception& e) {
    throw std::runtime_error(file + ": HDF5 error (" + what + "): " + e.getDetailMsg());
  } catch (const std::runtime_error& e) {
    // Our own checks inside f (missing object, duplicate dataset): add file and object.
    throw std::runtime_error(file + ": " + what + ": " + e.what());
  }
}

struct SilenceHdf5 {
  SilenceHdf5() { H5::Exception::dontPrint(); }
};

}  // namespace

struct H5File::Impl {
  H5::H5File file;
  bool open = true;
  bool in_memory = false;  // created for writing: the core driver holds the whole file

  bool LinkExists(const std::string& abs) const {
    if (abs == "/") return true;
    // Every prefix must exist for H5Lexists to answer rather than fail.
    size_t pos = 1;
    while (true) {
      const size_t next = abs.find('/', pos);
      const std::string prefix = abs.substr(0, next);
      if (H5Lexists(file.getId(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
      if (next == std::string::npos) return true;
      pos = next + 1;
    }
  }
  void EnsureGroup(const std::string& abs) {
    if (abs == "/") return;
    size_t pos = 1;
    while (true) {
      const size_t next = abs.find('/', pos);
      const std::string prefix = abs.substr(0, next);
      if (H5Lexists(file.getId(), prefix.c_str(), H5P_DEFAULT) <= 0) file.createGroup(prefix);
      if (next == std::string::npos) return;
      pos = next + 1;
    }
  }
  void EnsureParent(const std::string& abs) {
    const size_t slash = abs.find_last_of('/');
    if (slash > 0) EnsureGroup(abs.substr(0, slash));
  }
  // Calls f(H5::H5Object&) on the group or dataset at abs (H5Object's destructor is
  // protected, so the object cannot be handed out through a base-class pointer).
  template <typename F>
  auto WithObject(const std::string& abs, F&& f) const {
    if (abs == "/") {
      H5::Group g = file.openGroup("/");
      return f(static_cast<H5::H5Object&>(g));
    }
    if (!LinkExists(abs)) throw std::runtime_error("no object " + abs);
    switch (file.childObjType(abs)) {
      case H5O_TYPE_GROUP: {
        H5::Group g = file.openGroup(abs);
        return f(static_cast<H5::H5Object&>(g));
      }
      case H5O_TYPE_DATASET: {
        H5::DataSet d = file.openDataSet(abs);
        return f(static_cast<H5::H5Object&>(d));
      }
      default:
        throw std::runtime_error(abs + " is neither a group nor a dataset");
    }
  }
  static H5::Attribute NewAttr(H5::H5Object& obj, const std::string& name,
                               const H5::DataType& type) {
    if (obj.attrExists(name)) obj.removeAttr(name);
    return obj.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  }
  void WriteNumeric(const std::string& abs, const void* data, const std::vector<hsize_t>& dims,
                    const H5::PredType& file_type, const H5::PredType& mem_type,
                    const std::string& unit) {
    EnsureParent(abs);
    if (LinkExists(abs)) throw std::runtime_error("dataset " + abs + " already exists");
    H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
    H5::DataSet ds = file.createDataSet(abs, file_type, space);
    hsize_t n = 1;
    for (hsize_t d : dims) n *= d;
    if (n > 0) ds.write(data, mem_type);
    if (!unit.empty()) {
      H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
      st.setCset(H5T_CSET_UTF8);
      NewAttr(ds, "unit", st).write(st, unit);
    }
  }
};

H5File::H5File(std::string path, std::unique_ptr<Impl> impl)
    : path_(std::move(path)), impl_(std::move(impl)) {}
H5File::H5File(H5File&&) noexcept = default;
H5File& H5File::operator=(H5File&&) noexcept = default;
H5File::~H5File() {
  if (impl_ && impl_->open) {
    try {
      // A file created for writing lives in memory (core driver, no backing store): closing
      // it without Close() discards it, and nothing half-written reaches the disk.
      impl_->file.close();
    } catch (...) {
      // Destructors must not throw; Close() is the checked path.
    }
  }
}

H5File::Impl& H5File::impl() const {
  if (!impl_ || !impl_->open) throw std::runtime_error(path_ + ": HDF5 file is closed");
  return *impl_;
}

H5File H5File::Create(const std::string& path) {
  static SilenceHdf5 silence;
  return Guard(path, "create", [&] {
    // Written files are built in memory (the core driver without backing store) and reach
    // the disk only in Close(), through a checked write of the file image. HDF5 1.10's own
    // handling of a failed disk write is unsafe: after ENOSPC/EFBIG in H5Dwrite, closing
    // the file segfaults in H5F__close (seen with `ulimit -f`), so it never writes itself.
    // Fail early, as the disk-backed file did, when path cannot be created at all.
    std::FILE* probe = std::fopen(path.c_str(), "wb");
    if (probe == nullptr)
      throw std::runtime_error("cannot create: " + std::string(std::strerror(errno)));
    std::fclose(probe);
    H5::FileAccPropList fapl;
    fapl.setCore(1 << 20, false);
    auto impl = std::make_unique<Impl>();
    impl->file = H5::H5File(path, H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, fapl);
    impl->in_memory = true;
    return H5File(path, std::move(impl));
  });
}

H5File H5File::Open(const std::string& path) {
  static SilenceHdf5 silence;
  return Guard(path, "open", [&] {
    auto impl = std::make_unique<Impl>();
    impl->file = H5::H5File(path, H5F_ACC_RDONLY);
    return H5File(path, std::move(impl));
  });
}

void H5File::Close() {
  Impl& im = impl();
  std::vector<char> image;
  Guard(path_, "close", [&] {
    im.file.flush(H5F_SCOPE_GLOBAL);
    if (im.in_memory) {
      const hid_t id = im.file.getId();
      const ssize_t size = H5Fget_file_image(id, nullptr, 0);
      if (size < 0) throw std::runtime_error("cannot size the file image");
      image.resize(static_cast<size_t>(size));
      if (H5Fget_file_image(id, image.data(), image.size()) != size)
        throw std::runtime_error("cannot copy the file image");
    }
    im.file.close();
  });
  im.open = false;
  if (!im.in_memory) return;
  // The checked write: a full disk is a clear error, and the caller's AtomicOutput removes
  // the temporary it was writing.
  std::FILE* f = std::fopen(path_.c_str(), "wb");
  if (f == nullptr) throw std::runtime_error(path_ + ": cannot create: " + std::strerror(errno));
  const size_t written = image.empty() ? 0 : std::fwrite(image.data(), 1, image.size(), f);
  const int err = written == image.size() ? 0 : errno;
  const bool flushed = std::fflush(f) == 0;
  const int flush_err = flushed ? 0 : errno;
  const bool closed = std::fclose(f) == 0;
  if (written != image.size() || !flushed || !closed)
    throw std::runtime_error(path_ + ": write failed: " +
                             std::strerror(err         ? err
                                           : flush_err ? flush_err
                                                       : errno));
}

void H5File::CreateGroup(const std::string& path) {
  Impl& im = impl();
  Guard(path_, path, [&] { im.EnsureGroup(Normalize(path)); });
}

bool H5File::Exists(const std::string& path) const {
  Impl& im = impl();
  return Guard(path_, path, [&] { return im.LinkExists(Normalize(path)); });
}

void H5File::WriteDataset1D(const std::string& path, const std::vector<double>& data,
                            const std::string& unit) {
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), {data.size()}, H5::PredType::IEEE_F64LE,
                    H5::PredType::NATIVE_DOUBLE, unit);
  });
}

void H5File::WriteDataset2D(const std::string& path, const std::vector<double>& data, size_t rows,
                            size_t cols, const std::string& unit) {
  if (data.size() != rows * cols)
    throw std::invalid_argument(path_ + ": " + path + ": data size " + std::to_string(data.size()) +
                                " != " + std::to_string(rows) + " x " + std::to_string(cols));
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), {rows, cols}, H5::PredType::IEEE_F64LE,
                    H5::PredType::NATIVE_DOUBLE, unit);
  });
}

void H5File::WriteInt64Dataset1D(const std::string& path, const std::vector<int64_t>& data,
                                 const std::string& unit) {
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), {data.size()}, H5::PredType::STD_I64LE,
                    H5::PredType::NATIVE_INT64, unit);
  });
}

namespace {
template <typename T>
void CheckDims(const std::string& file, const std::string& path, const std::vector<T>& data,
               const std::vector<size_t>& dims, std::vector<hsize_t>* out) {
  size_t n = 1;
  for (size_t d : dims) {
    n *= d;
    out->push_back(static_cast<hsize_t>(d));
  }
  if (n != data.size())
    throw std::invalid_argument(file + ": " + path + ": data size " + std::to_string(data.size()) +
                                " does not match the shape (" + std::to_string(n) + " values)");
}
}  // namespace

void H5File::WriteFloat32Dataset(const std::string& path, const std::vector<float>& data,
                                 const std::vector<size_t>& dims, const std::string& unit) {
  std::vector<hsize_t> d;
  CheckDims(path_, path, data, dims, &d);
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), d, H5::PredType::IEEE_F32LE,
                    H5::PredType::NATIVE_FLOAT, unit);
  });
}

void H5File::WriteUint8Dataset(const std::string& path, const std::vector<uint8_t>& data,
                               const std::vector<size_t>& dims, const std::string& unit) {
  std::vector<hsize_t> d;
  CheckDims(path_, path, data, dims, &d);
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), d, H5::PredType::STD_U8LE,
                    H5::PredType::NATIVE_UINT8, unit);
  });
}

void H5File::WriteInt32Dataset(const std::string& path, const std::vector<int32_t>& data,
                               const std::vector<size_t>& dims, const std::string& unit) {
  std::vector<hsize_t> d;
  CheckDims(path_, path, data, dims, &d);
  Impl& im = impl();
  Guard(path_, path, [&] {
    im.WriteNumeric(Normalize(path), data.data(), d, H5::PredType::STD_I32LE,
                    H5::PredType::NATIVE_INT32, unit);
  });
}

void H5File::WriteTable(const std::string& path, const H5Table& table) {
  const size_t nc = table.columns.size();
  if (nc == 0) throw std::invalid_argument(path_ + ": " + path + ": table without columns");
  std::vector<double> buf;
  buf.reserve(nc * table.rows.size());
  for (const auto& r : table.rows) {
    if (r.size() != nc)
      throw std::invalid_argument(path_ + ": " + path + ": row of " + std::to_string(r.size()) +
                                  " values for " + std::to_string(nc) + " columns");
    buf.insert(buf.end(), r.begin(), r.end());
  }
  Impl& im = impl();
  Guard(path_, path, [&] {
    const std::string abs = Normalize(path);
    im.EnsureParent(abs);
    H5::CompType type(nc * sizeof(double));
    for (size_t i = 0; i < nc; ++i)
      type.insertMember(table.columns[i], i * sizeof(double), H5::PredType::NATIVE_DOUBLE);
    const hsize_t dims[1] = {table.rows.size()};
    H5::DataSet ds = im.file.createDataSet(abs, type, H5::DataSpace(1, dims));
    if (!buf.empty()) ds.write(buf.data(), type);
  });
}

void H5File::WriteStringAttr(const std::string& object_path, const std::string& name,
                             const std::string& value) {
  Impl& im = impl();
  Guard(path_, object_path + "@" + name, [&] {
    im.WithObject(Normalize(object_path), [&](H5::H5Object& obj) {
      H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
      st.setCset(H5T_CSET_UTF8);
      im.NewAttr(obj, name, st).write(st, value);
    });
  });
}

void H5File::WriteDoubleAttr(const std::string& object_path, const std::string& name,
                             double value) {
  Impl& im = impl();
  Guard(path_, object_path + "@" + name, [&] {
    im.WithObject(Normalize(object_path), [&](H5::H5Object& obj) {
      im.NewAttr(obj, name, H5::PredType::IEEE_F64LE).write(H5::PredType::NATIVE_DOUBLE, &value);
    });
  });
}

void H5File::WriteInt64Attr(const std::string& object_path, const std::string& name,
                            int64_t value) {
  Impl& im = impl();
  Guard(path_, object_path + "@" + name, [&] {
    im.WithObject(Normalize(object_path), [&](H5::H5Object& obj) {
      im.NewAttr(obj, name, H5::PredType::STD_I64LE).write(H5::PredType::NATIVE_INT64, &value);
    });
  });
}

H5Dataset H5File::ReadDataset(const std::string& path) const {
  Impl& im = impl();
  return Guard(path_, path, [&] {
    H5::DataSet ds = im.file.openDataSet(Normalize(path));
    H5::DataSpace space = ds.getSpace();
    const int rank = space.getSimpleExtentNdims();
    std::vector<hsize_t> dims(rank);
    if (rank > 0) space.getSimpleExtentDims(dims.data());
    H5Dataset out;
    size_t n = 1;
    for (hsize_t d : dims) {
      out.dims.push_back(static_cast<size_t>(d));
      n *= static_cast<size_t>(d);
    }
    out.data.resize(n);
    if (n > 0) ds.read(out.data.data(), H5::PredType::NATIVE_DOUBLE);
    return out;
  });
}

H5Table H5File::ReadTable(const std::string& path) const {
  Impl& im = impl();
  return Guard(path_, path, [&] {
    H5::DataSet ds = im.file.openDataSet(Normalize(path));
    H5::CompType file_type = ds.getCompType();
    H5Table t;
    const int nc = file_type.getNmembers();
    H5::CompType mem(static_cast<size_t>(nc) * sizeof(double));
    for (int i = 0; i < nc; ++i) {
      t.columns.push_back(file_type.getMemberName(i));
      mem.insertMember(t.columns.back(), i * sizeof(double), H5::PredType::NATIVE_DOUBLE);
    }
    hsize_t n = 0;
    ds.getSpace().getSimpleExtentDims(&n);
    std::vector<double> buf(n * nc);
    if (!buf.empty()) ds.read(buf.data(), mem);
    for (hsize_t r = 0; r < n; ++r)
      t.rows.emplace_back(buf.begin() + r * nc, buf.begin() + (r + 1) * nc);
    return t;
  });
}

std::string H5File::ReadStringAttr(const std::string& object_path, const std::string& name) const {
  Impl& im = impl();
  return Guard(path_, object_path + "@" + name, [&] {
    return im.WithObject(Normalize(object_path), [&](H5::H5Object& obj) {
      H5::Attribute a = obj.openAttribute(name);
      std::string v;
      a.read(a.getStrType(), v);
      return v;
    });
  });
}

double H5File::ReadDoubleAttr(const std::string& object_path, const std::string& name) const {
  Impl& im = impl();
  return Guard(path_, object_path + "@" + name, [&] {
    return im.WithObject(Normalize(object_path), [&](H5::H5Object& obj) {
      double v = 0.0;
      obj.openAttribute(name).read(H5::PredType::NATIVE_DOUBLE, &v);
      return v;
    });
  });
}

// ---------------------------------------------------------------------------------------

void FieldRecord::Init(const model::RoadModel& m, int n_avs) {
  *this = FieldRecord();
  cells = m.cells;
  avs = n_avs;
  x.resize(m.cells);
  for (int j = 0; j < m.cells; ++j) x[j] = m.CellCentre(j);
}

void FieldRecord::Append(const model::RoadModel& m, const model::RoadData& d) {
  if (static_cast<int>(d.rho.size()) != cells)
    throw std::logic_error("FieldRecord::Append: road has " + std::to_string(d.rho.size()) +
                           " cells, record " + std::to_string(cells));
  t.push_back(d.t);
  const bool dyn = d.gamma.size() == d.rho.size();
  for (int j = 0; j < cells; ++j) {
    density.push_back(d.rho[j]);
    // Speed from the current speed limit (dynamic zones change it), eq. E:velocity.
    const double g = dyn ? d.gamma[j] : m.gamma[j];
    speed.push_back(model::Speed(g, m.rho_max, d.rho[j]));
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const size_t base = av_position.size();
  av_position.resize(base + avs, nan);
  av_speed.resize(base + avs, nan);
  for (size_t i = 0; i < d.avs.size(); ++i) {
    const model::AvState& a = d.avs[i];
    const int64_t col = (a.id >= 0 && a.id < avs) ? a.id : static_cast<int64_t>(i);
    if (col >= avs || !a.on_road) continue;
    av_position[base + col] = a.position_m;
    av_speed[base + col] = a.speed_mps;
  }
  inflow.push_back(d.cum_inflow_veh);
  outflow.push_back(d.cum_outflow_veh);
  queue.push_back(d.queue_veh);
}

void WriteFieldRecord(H5File& f, const std::string& group, const FieldRecord& r) {
  const size_t nf = r.t.size();
  f.CreateGroup(group);
  f.WriteDataset1D(Join(group, "x"), r.x, "m");
  f.WriteDataset1D(Join(group, "t"), r.t, "s");
  f.WriteDataset2D(Join(group, "density"), r.density, nf, r.cells, "veh/m");
  f.WriteDataset2D(Join(group, "speed"), r.speed, nf, r.cells, "m/s");
  f.WriteDataset2D(Join(group, "av/position"), r.av_position, nf, r.avs, "m");
  f.WriteDataset2D(Join(group, "av/speed"), r.av_speed, nf, r.avs, "m/s");
  f.WriteDataset1D(Join(group, "counts/inflow"), r.inflow, "veh");
  f.WriteDataset1D(Join(group, "counts/outflow"), r.outflow, "veh");
  f.WriteDataset1D(Join(group, "counts/queue"), r.queue, "veh");
}

FieldRecord ReadFieldRecord(const H5File& f, const std::string& group) {
  FieldRecord r;
  auto get = [&](const std::string& name) { return f.ReadDataset(Join(group, name)); };
  r.x = get("x").data;
  r.t = get("t").data;
  r.cells = static_cast<int>(r.x.size());
  r.density = get("density").data;
  r.speed = get("speed").data;
  H5Dataset pos = get("av/position");
  r.avs = pos.dims.size() == 2 ? static_cast<int>(pos.dims[1]) : 0;
  r.av_position = std::move(pos.data);
  r.av_speed = get("av/speed").data;
  r.inflow = get("counts/inflow").data;
  r.outflow = get("counts/outflow").data;
  r.queue = get("counts/queue").data;
  return r;
}

void WriteRootAttributes(H5File& f, const std::string& config_toml) {
  f.WriteStringAttr("/", "vsl_version", VSL_VERSION);
  f.WriteStringAttr("/", "config", config_toml);
  f.WriteStringAttr("/", "units", kUnitsAttr);
}

}  // namespace vsl::io
