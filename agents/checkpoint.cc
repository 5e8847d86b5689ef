#include "agents/checkpoint.h"

#include <ATen/core/ivalue.h>
#include <torch/serialize/output-archive.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "src/io/atomic_file.h"
#include "src/model/input_error.h"

namespace vsl::agents {
namespace {

torch::Tensor BytesToTensor(const std::string& s) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(s.size())}, torch::kUInt8);
  if (!s.empty()) std::memcpy(t.data_ptr<uint8_t>(), s.data(), s.size());
  return t;
}

std::string TensorToBytes(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous().to(torch::kUInt8);
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()),
                     static_cast<size_t>(c.numel()));
}

template <typename T>
torch::Tensor VecToTensor(const std::vector<T>& v, torch::Dtype dtype) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(v.size())}, dtype);
  if (!v.empty()) std::memcpy(t.data_ptr(), v.data(), v.size() * sizeof(T));
  return t;
}

template <typename T>
std::vector<T> TensorToVec(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  std::vector<T> v(static_cast<size_t>(c.numel()));
  if (!v.empty()) std::memcpy(v.data(), c.data_ptr(), v.size() * sizeof(T));
  return v;
}

void WriteInt(torch::serialize::OutputArchive& a, const std::string& k, int64_t v) {
  a.write(k, c10::IValue(v));
}
void WriteDouble(torch::serialize::OutputArchive& a, const std::string& k, double v) {
  a.write(k, c10::IValue(v));
}
void WriteString(torch::serialize::OutputArchive& a, const std::string& k, const std::string& v) {
  a.write(k, c10::IValue(v));
}

}  // namespace

std::string SerializeCheckpoint(const PolicyArch& arch, const ActorCriticImpl& policy,
                                const torch::optim::Optimizer* optimizer,
                                const TrainingState& state) {
  torch::serialize::OutputArchive a;
  WriteInt(a, "vsl_checkpoint_format", kCheckpointFormat);
  {
    torch::serialize::OutputArchive model;
    policy.save(model);
    a.write("model", model);
  }
  if (optimizer != nullptr) {
    torch::serialize::OutputArchive opt;
    optimizer->save(opt);
    a.write("optimizer", opt);
  }
  WriteInt(a, "arch_obs_dim", arch.obs_dim);
  WriteDouble(a, "arch_action_low", arch.action_low);
  WriteDouble(a, "arch_action_high", arch.action_high);
  a.write("arch_obs_positions_m", VecToTensor(arch.obs_positions_m, torch::kFloat64));
  std::vector<int64_t> hidden(arch.options.hidden_sizes.begin(), arch.options.hidden_sizes.end());
  a.write("arch_hidden_sizes", VecToTensor(hidden, torch::kInt64));
  WriteString(a, "arch_activation", arch.options.activation);
  WriteInt(a, "arch_shared_trunk", arch.options.shared_trunk ? 1 : 0);
  WriteDouble(a, "arch_log_std_init", arch.options.log_std_init);
  WriteDouble(a, "arch_obs_clip", arch.options.obs_clip);
  WriteInt(a, "arch_obs_norm", arch.options.obs_norm ? 1 : 0);

  if (state.sample_rng_state.defined()) a.write("sample_rng_state", state.sample_rng_state);
  if (state.default_rng_state.defined()) a.write("default_rng_state", state.default_rng_state);
  a.write("env_state", BytesToTensor(state.env_state));
  a.write("obs", VecToTensor(state.obs, torch::kFloat32));
  a.write("ep_return", VecToTensor(state.ep_return, torch::kFloat64));
  a.write("ep_length", VecToTensor(state.ep_length, torch::kInt64));
  a.write("recent_returns", VecToTensor(state.recent_returns, torch::kFloat64));
  WriteInt(a, "update", state.update);
  WriteInt(a, "steps", state.steps);
  WriteInt(a, "episodes", state.episodes);
  WriteInt(a, "best_update", state.best_update);
  WriteDouble(a, "wall_s", state.wall_s);
  WriteDouble(a, "best_eval_return", state.best_eval_return);
  WriteString(a, "config", state.config_text);
  std::ostringstream os(std::ios::binary);
  a.save_to(os);
  return os.str();
}

void WriteCheckpoint(const std::string& path, const PolicyArch& arch,
                     const ActorCriticImpl& policy, const torch::optim::Optimizer* optimizer,
                     const TrainingState& state) {
  io::WriteFileAtomic(path, SerializeCheckpoint(arch, policy, optimizer, state));
}

CheckpointReader::CheckpointReader(const std::string& path) : path_(path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": cannot read checkpoint");
  }
  try {
    archive_.load_from(path);
  } catch (const c10::Error& e) {
    throw InputError(path + ": not a torch archive: " + e.what_without_backtrace());
  }
  try {
    c10::IValue v;
    if (!archive_.try_read("vsl_checkpoint_format", v) || !v.isInt())
      throw InputError(path + ": not a vsl training checkpoint (no vsl_checkpoint_format)");
    if (v.toInt() != kCheckpointFormat)
      throw InputError(path + ": checkpoint format " + std::to_string(v.toInt()) +
                       " is not supported (expected " + std::to_string(kCheckpointFormat) +
                       ")");
    auto read_int = [&](const std::string& k) {
      c10::IValue x;
      archive_.read(k, x);
      return x.toInt();
    };
    auto read_double = [&](const std::string& k) {
      c10::IValue x;
      archive_.read(k, x);
      return x.toDouble();
    };
    auto read_string = [&](const std::string& k) {
      c10::IValue x;
      archive_.read(k, x);
      return x.toStringRef();
    };
    auto read_tensor = [&](const std::string& k) {
      torch::Tensor t;
      archive_.read(k, t);
      return t;
    };
    arch_.obs_dim = static_cast<int>(read_int("arch_obs_dim"));
    arch_.action_low = read_double("arch_action_low");
    arch_.action_high = read_double("arch_action_high");
    arch_.obs_positions_m = TensorToVec<double>(read_tensor("arch_obs_positions_m"));
    arch_.options.hidden_sizes.clear();
    for (int64_t h : TensorToVec<int64_t>(read_tensor("arch_hidden_sizes")))
      arch_.options.hidden_sizes.push_back(static_cast<int>(h));
    arch_.options.activation = read_string("arch_activation");
    arch_.options.shared_trunk = read_int("arch_shared_trunk") != 0;
    arch_.options.log_std_init = read_double("arch_log_std_init");
    arch_.options.obs_clip = read_double("arch_obs_clip");
    arch_.options.obs_norm = read_int("arch_obs_norm") != 0;

    torch::Tensor t;
    if (archive_.try_read("sample_rng_state", t)) state_.sample_rng_state = t;
    torch::Tensor d;
    if (archive_.try_read("default_rng_state", d)) state_.default_rng_state = d;
    state_.env_state = TensorToBytes(read_tensor("env_state"));
    state_.obs = TensorToVec<float>(read_tensor("obs"));
    state_.ep_return = TensorToVec<double>(read_tensor("ep_return"));
    state_.ep_length = TensorToVec<int64_t>(read_tensor("ep_length"));
    state_.recent_returns = TensorToVec<double>(read_tensor("recent_returns"));
    state_.update = read_int("update");
    state_.steps = read_int("steps");
    state_.episodes = read_int("episodes");
    state_.best_update = read_int("best_update");
    state_.wall_s = read_double("wall_s");
    state_.best_eval_return = read_double("best_eval_return");
    state_.config_text = read_string("config");
  } catch (const c10::Error& e) {
    throw InputError(path + ": incomplete vsl checkpoint: " + e.what_without_backtrace());
  }
  try {
    arch_.options.Validate();
  } catch (const InputError& e) {
    throw InputError(path + ": invalid architecture in checkpoint: " + e.what());
  }
}

ActorCritic CheckpointReader::MakePolicy() {
  ActorCritic p(arch_.obs_dim, arch_.action_low, arch_.action_high, arch_.options);
  LoadPolicy(*p);
  return p;
}

void CheckpointReader::LoadPolicy(ActorCriticImpl& policy) {
  try {
    torch::serialize::InputArchive model;
    archive_.read("model", model);
    policy.load(model);
  } catch (const c10::Error& e) {
    throw InputError(path_ + ": model weights do not match the network: " +
                     e.what_without_backtrace());
  }
}

void CheckpointReader::LoadOptimizer(torch::optim::Optimizer& optimizer) {
  try {
    torch::serialize::InputArchive opt;
    archive_.read("optimizer", opt);
    optimizer.load(opt);
  } catch (const c10::Error& e) {
    throw InputError(path_ + ": optimizer state does not match: " + e.what_without_backtrace());
  }
}

}  // namespace vsl::agents
