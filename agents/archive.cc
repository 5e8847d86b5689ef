#include "agents/archive.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cstring>
#include <exception>
#include <fstream>
#include <mutex>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

template <typename T>
torch::Tensor VecToTensor(const std::vector<T>& v, torch::Dtype dtype) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(v.size())}, dtype);
  if (!v.empty()) std::memcpy(t.data_ptr(), v.data(), v.size() * sizeof(T));
  return t;
}

template <typename T>
std::vector<T> TensorToVec(const torch::Tensor& t, torch::Dtype dtype) {
  const torch::Tensor c = t.to(dtype).contiguous();
  std::vector<T> v(static_cast<size_t>(c.numel()));
  if (!v.empty()) std::memcpy(v.data(), c.data_ptr(), v.size() * sizeof(T));
  return v;
}

}  // namespace

ArchiveWriter::ArchiveWriter(const std::string& format_key, int64_t format) {
  Int(format_key, format);
}
void ArchiveWriter::Int(const std::string& key, int64_t v) { a_.write(key, c10::IValue(v)); }
void ArchiveWriter::Double(const std::string& key, double v) { a_.write(key, c10::IValue(v)); }
void ArchiveWriter::String(const std::string& key, const std::string& v) {
  a_.write(key, c10::IValue(v));
}
void ArchiveWriter::Bytes(const std::string& key, const std::string& v) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(v.size())}, torch::kUInt8);
  if (!v.empty()) std::memcpy(t.data_ptr<uint8_t>(), v.data(), v.size());
  a_.write(key, t);
}
void ArchiveWriter::Doubles(const std::string& key, const std::vector<double>& v) {
  a_.write(key, VecToTensor(v, torch::kFloat64));
}
void ArchiveWriter::Floats(const std::string& key, const std::vector<float>& v) {
  a_.write(key, VecToTensor(v, torch::kFloat32));
}
void ArchiveWriter::Ints(const std::string& key, const std::vector<int64_t>& v) {
  a_.write(key, VecToTensor(v, torch::kInt64));
}
void ArchiveWriter::Tensor(const std::string& key, const torch::Tensor& t) {
  if (t.defined()) a_.write(key, t);
}
void ArchiveWriter::Module(const std::string& key, const torch::nn::Module& m) {
  torch::serialize::OutputArchive sub;
  m.save(sub);
  a_.write(key, sub);
}
void ArchiveWriter::Optimizer(const std::string& key, const torch::optim::Optimizer& o) {
  torch::serialize::OutputArchive sub;
  o.save(sub);
  a_.write(key, sub);
}
std::string ArchiveWriter::Serialize() {
  std::ostringstream os(std::ios::binary);
  a_.save_to(os);
  return os.str();
}

// ---------------------------------------------------------------------------------------
ArchiveReader::ArchiveReader(std::string name, std::string kind)
    : name_(std::move(name)), kind_(std::move(kind)) {}

ArchiveReader ArchiveReader::FromFile(const std::string& path, const std::string& kind,
                                      const std::string& format_key, int64_t format) {
  ArchiveReader r(path, kind);
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": cannot read " + kind);
  }
  try {
    r.a_.load_from(path);
  } catch (const c10::Error& e) {
    throw InputError(path + ": not a torch archive: " + e.what_without_backtrace());
  }
  r.CheckFormat(format_key, format);
  return r;
}

ArchiveReader ArchiveReader::FromBytes(const std::string& bytes, const std::string& name,
                                       const std::string& kind, const std::string& format_key,
                                       int64_t format) {
  ArchiveReader r(name, kind);
  try {
    r.a_.load_from(bytes.data(), bytes.size());
  } catch (const c10::Error& e) {
    throw InputError(name + ": not a torch archive: " + e.what_without_backtrace());
  }
  r.CheckFormat(format_key, format);
  return r;
}

void ArchiveReader::CheckFormat(const std::string& format_key, int64_t format) {
  c10::IValue v;
  bool ok = false;
  try {
    ok = a_.try_read(format_key, v) && v.isInt();
  } catch (const c10::Error&) {
    ok = false;
  }
  if (!ok) throw InputError(name_ + ": not a vsl " + kind_ + " (no " + format_key + ")");
  if (v.toInt() != format)
    throw InputError(name_ + ": " + kind_ + " format " + std::to_string(v.toInt()) +
                     " is not supported (expected " + std::to_string(format) + ")");
}

void ArchiveReader::Fail(const std::string& key, const std::string& why) const {
  throw InputError(name_ + ": " + kind_ + " entry '" + key + "' " + why);
}

c10::IValue ArchiveReader::Value(const std::string& key) {
  c10::IValue v;
  try {
    a_.read(key, v);
  } catch (const std::exception&) {
    // A missing attribute is torch::jit::ObjectAttributeError (a std::runtime_error, not a
    // c10::Error): both are this file's fault, an InputError naming the entry.
    Fail(key, "is missing or malformed");
  }
  return v;
}

int64_t ArchiveReader::Int(const std::string& key) {
  const c10::IValue v = Value(key);
  if (!v.isInt()) Fail(key, "is missing or malformed");
  return v.toInt();
}

double ArchiveReader::Double(const std::string& key) {
  const c10::IValue v = Value(key);
  if (!v.isDouble()) Fail(key, "is missing or malformed");
  return v.toDouble();
}

std::string ArchiveReader::String(const std::string& key) {
  const c10::IValue v = Value(key);
  if (!v.isString()) Fail(key, "is missing or malformed");
  return v.toStringRef();
}

torch::Tensor ArchiveReader::Tensor(const std::string& key) {
  torch::Tensor t;
  try {
    a_.read(key, t);
  } catch (const std::exception&) {  // as in Value()
    Fail(key, "is missing or malformed");
  }
  if (!t.defined()) Fail(key, "is missing or malformed");
  return t;
}

std::string ArchiveReader::Bytes(const std::string& key) {
  const torch::Tensor t = Tensor(key);
  if (t.scalar_type() != torch::kUInt8) Fail(key, "is not a byte tensor");
  const torch::Tensor c = t.contiguous();
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()),
                     static_cast<size_t>(c.numel()));
}

std::vector<double> ArchiveReader::Doubles(const std::string& key) {
  return TensorToVec<double>(Tensor(key), torch::kFloat64);
}
std::vector<float> ArchiveReader::Floats(const std::string& key) {
  return TensorToVec<float>(Tensor(key), torch::kFloat32);
}
std::vector<int64_t> ArchiveReader::Ints(const std::string& key) {
  return TensorToVec<int64_t>(Tensor(key), torch::kInt64);
}

bool ArchiveReader::TryInt(const std::string& key, int64_t* v) {
  c10::IValue x;
  try {
    if (!a_.try_read(key, x)) return false;
  } catch (const c10::Error&) {
    Fail(key, "is malformed");
  }
  if (!x.isInt()) Fail(key, "is malformed");
  *v = x.toInt();
  return true;
}

bool ArchiveReader::TryTensor(const std::string& key, torch::Tensor* t) {
  try {
    return a_.try_read(key, *t);
  } catch (const c10::Error&) {
    Fail(key, "is malformed");
  }
}

void ArchiveReader::LoadModule(const std::string& key, torch::nn::Module& m) {
  try {
    torch::serialize::InputArchive sub;
    a_.read(key, sub);
    m.load(sub);
  } catch (const c10::Error& e) {
    Fail(key, std::string("does not fit the network: ") + e.what_without_backtrace());
  }
}

void ArchiveReader::LoadOptimizer(const std::string& key, torch::optim::Optimizer& o) {
  try {
    torch::serialize::InputArchive sub;
    a_.read(key, sub);
    o.load(sub);
  } catch (const c10::Error& e) {
    Fail(key, std::string("does not fit the optimizer: ") + e.what_without_backtrace());
  }
}

torch::Tensor DefaultRngState() {
  auto def = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(def.mutex());
  return def.get_state();
}

void SetDefaultRngState(const torch::Tensor& state) {
  auto def = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(def.mutex());
  def.set_state(state);
}

}  // namespace vsl::agents
