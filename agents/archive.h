// The one reader / writer of the trainers' checkpoint files (agents/checkpoint.h for the
// policy, agents/tse/checkpoint.h for the TSE predictor): a torch::serialize archive whose
// first entry names the format and its version, then typed entries. The writer serializes to
// bytes (the run directory writes them atomically, agents/run_dir.h); the reader opens a file
// or bytes (a checkpoint broadcast by rank 0, agents/distributed.h) and turns every missing,
// mistyped or foreign entry into a vsl::InputError naming the file and the entry.
//
// The one trainer-state serialiser: a checkpoint's entries are listed once, in a function
// template `template <class Io, class S> void Entries(Io& io, S& s)` that calls
// io.Int("key", s.field), io.Double(...), ...; ArchiveOut writes each field (S const),
// ArchiveIn sets it, so each key is named in one place and the writer and the reader read
// the same list in the same order. SerializeTrainerState writes the model and optimizer
// sub-archives, then the list (agents/checkpoint.cc, agents/tse/checkpoint.cc).
#ifndef VSL_AGENTS_ARCHIVE_H_
#define VSL_AGENTS_ARCHIVE_H_

#include <ATen/core/ivalue.h>
#include <torch/nn/module.h>
#include <torch/optim/optimizer.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>

#include <cstdint>
#include <string>
#include <vector>

namespace vsl::agents {

class ArchiveWriter {
 public:
  // format_key: the entry that identifies the file kind ("vsl_checkpoint_format").
  ArchiveWriter(const std::string& format_key, int64_t format);
  void Int(const std::string& key, int64_t v);
  void Double(const std::string& key, double v);
  void String(const std::string& key, const std::string& v);
  void Bytes(const std::string& key, const std::string& v);  // as a uint8 tensor
  void Doubles(const std::string& key, const std::vector<double>& v);
  void Floats(const std::string& key, const std::vector<float>& v);
  void Ints(const std::string& key, const std::vector<int64_t>& v);
  void Tensor(const std::string& key, const torch::Tensor& t);  // skipped when undefined
  void Module(const std::string& key, const torch::nn::Module& m);
  void Optimizer(const std::string& key, const torch::optim::Optimizer& o);
  std::string Serialize();

 private:
  torch::serialize::OutputArchive a_;
};

class ArchiveReader {
 public:
  // kind: the file kind in messages ("training checkpoint"). Throws vsl::InputError when the
  // file is missing, is not a torch archive, lacks format_key or has another version.
  static ArchiveReader FromFile(const std::string& path, const std::string& kind,
                                const std::string& format_key, int64_t format);
  // The same from the bytes of a file; `name` is the file in messages.
  static ArchiveReader FromBytes(const std::string& bytes, const std::string& name,
                                 const std::string& kind, const std::string& format_key,
                                 int64_t format);

  // Required entries: vsl::InputError "<name>: <kind> entry '<key>' is missing or malformed".
  int64_t Int(const std::string& key);
  double Double(const std::string& key);
  std::string String(const std::string& key);
  std::string Bytes(const std::string& key);
  std::vector<double> Doubles(const std::string& key);
  std::vector<float> Floats(const std::string& key);
  std::vector<int64_t> Ints(const std::string& key);
  torch::Tensor Tensor(const std::string& key);
  // Optional entries: false (output untouched) when absent.
  bool TryInt(const std::string& key, int64_t* v);
  bool TryTensor(const std::string& key, torch::Tensor* t);
  // Sub-archives into an existing module / optimizer: InputError when they do not fit.
  void LoadModule(const std::string& key, torch::nn::Module& m);
  void LoadOptimizer(const std::string& key, torch::optim::Optimizer& o);

  const std::string& name() const { return name_; }
  const std::string& kind() const { return kind_; }
  // The InputError of a bad entry (for checks the caller makes on values it read).
  [[noreturn]] void Fail(const std::string& key, const std::string& why) const;

 private:
  ArchiveReader(std::string name, std::string kind);
  c10::IValue Value(const std::string& key);
  void CheckFormat(const std::string& format_key, int64_t format);

  std::string name_, kind_;
  torch::serialize::InputArchive a_;
};

// Writes the fields an entry list names (see the top of this file).
class ArchiveOut {
 public:
  static constexpr bool kReading = false;
  explicit ArchiveOut(ArchiveWriter& w) : w_(w) {}
  template <class T>
  void Int(const std::string& key, const T& v) {
    w_.Int(key, static_cast<int64_t>(v));
  }
  void Flag(const std::string& key, bool v) { w_.Int(key, v ? 1 : 0); }
  void Double(const std::string& key, double v) { w_.Double(key, v); }
  void String(const std::string& key, const std::string& v) { w_.String(key, v); }
  void Bytes(const std::string& key, const std::string& v) { w_.Bytes(key, v); }
  void Doubles(const std::string& key, const std::vector<double>& v) { w_.Doubles(key, v); }
  void Floats(const std::string& key, const std::vector<float>& v) { w_.Floats(key, v); }
  template <class T>
  void Ints(const std::string& key, const std::vector<T>& v) {
    w_.Ints(key, std::vector<int64_t>(v.begin(), v.end()));
  }
  // Always written; ArchiveIn keeps the field's value when the entry is absent.
  void OptionalInt(const std::string& key, int64_t v) { w_.Int(key, v); }
  // Skipped when undefined; ArchiveIn leaves the field undefined when absent.
  void OptionalTensor(const std::string& key, const torch::Tensor& t) { w_.Tensor(key, t); }

 private:
  ArchiveWriter& w_;
};

// Sets the fields an entry list names; a missing or mistyped required entry is the
// reader's InputError naming the file and the key.
class ArchiveIn {
 public:
  static constexpr bool kReading = true;
  explicit ArchiveIn(ArchiveReader& r) : r_(r) {}
  template <class T>
  void Int(const std::string& key, T& v) {
    v = static_cast<T>(r_.Int(key));
  }
  void Flag(const std::string& key, bool& v) { v = r_.Int(key) != 0; }
  void Double(const std::string& key, double& v) { v = r_.Double(key); }
  void String(const std::string& key, std::string& v) { v = r_.String(key); }
  void Bytes(const std::string& key, std::string& v) { v = r_.Bytes(key); }
  void Doubles(const std::string& key, std::vector<double>& v) { v = r_.Doubles(key); }
  void Floats(const std::string& key, std::vector<float>& v) { v = r_.Floats(key); }
  template <class T>
  void Ints(const std::string& key, std::vector<T>& v) {
    const std::vector<int64_t> x = r_.Ints(key);
    v.assign(x.begin(), x.end());
  }
  void OptionalInt(const std::string& key, int64_t& v) { r_.TryInt(key, &v); }
  void OptionalTensor(const std::string& key, torch::Tensor& t) { r_.TryTensor(key, &t); }
  [[noreturn]] void Fail(const std::string& key, const std::string& why) const {
    r_.Fail(key, why);
  }

 private:
  ArchiveReader& r_;
};

// A trainer's checkpoint bytes: the format entry, the model's and (when given) the
// optimizer's sub-archives, then `entries(ArchiveOut&)`.
template <class Entries>
std::string SerializeTrainerState(const std::string& format_key, int64_t format,
                                  const torch::nn::Module& model,
                                  const torch::optim::Optimizer* optimizer, Entries&& entries) {
  ArchiveWriter w(format_key, format);
  w.Module("model", model);
  if (optimizer != nullptr) w.Optimizer("optimizer", *optimizer);
  ArchiveOut out(w);
  entries(out);
  return w.Serialize();
}

// The state of at::detail::getDefaultCPUGenerator() (weight init, dropout), as a uint8
// tensor, and its restore; under the generator's mutex.
torch::Tensor DefaultRngState();
void SetDefaultRngState(const torch::Tensor& state);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_ARCHIVE_H_
