#include "src/planner/policy.h"

#include <ATen/Parallel.h>
#include <torch/script.h>

#include <cmath>
#include <sstream>

#include "src/io/atomic_file.h"
#include "src/model/input_error.h"
#include "src/planner/policy_archive.h"
#include "src/planner/planner_options.h"

namespace vsl::planner {
namespace {

// First line of a (long, multi-line) LibTorch error message.
std::string FirstLine(const std::string& s) {
  const std::size_t eol = s.find('\n');
  return eol == std::string::npos ? s : s.substr(0, eol);
}

[[noreturn]] void Mismatch(const std::string& path, const std::string& what) {
  throw InputError(path + ": incompatible policy: " + what);
}

// Runs forward on obs [batch, dim] and returns the [batch] outputs as doubles; shape and
// exceptions are reported as InputError naming the policy file.
std::vector<double> Forward(torch::jit::Module& m, const float* obs, std::size_t batch,
                            std::size_t dim, const std::string& path) {
  c10::InferenceMode guard;
  torch::Tensor in =
      torch::from_blob(const_cast<float*>(obs),
                       {static_cast<int64_t>(batch), static_cast<int64_t>(dim)},
                       torch::TensorOptions().dtype(torch::kFloat32));
  c10::IValue out;
  try {
    out = m.forward({in});
  } catch (const std::exception& e) {
    Mismatch(path, "forward(obs[" + std::to_string(batch) + ", " + std::to_string(dim) +
                       "]) failed (obs dim mismatch? obs_dim must equal the " +
                       std::to_string(dim) + " obs_positions_m): " + FirstLine(e.what()));
  }
  if (!out.isTensor()) Mismatch(path, "forward must return a Tensor");
  torch::Tensor t = out.toTensor();
  if (t.dim() != 2 || t.size(0) != static_cast<int64_t>(batch) || t.size(1) != 1) {
    std::ostringstream os;
    os << "forward must return [" << batch << ", 1], got " << t.sizes();
    Mismatch(path, os.str());
  }
  t = t.to(torch::kFloat64).contiguous();
  const double* p = t.data_ptr<double>();
  return std::vector<double>(p, p + batch);
}

}  // namespace

void CheckPolicyOutputs(const double* rho_b, std::size_t batch, double lo, double hi,
                        const std::string& name) {
  const double tol = 1e-6 * std::max(1.0, std::abs(hi));
  for (std::size_t i = 0; i < batch; ++i) {
    if (!std::isfinite(rho_b[i]))
      throw InputError(name + ": policy output " + FormatValue(rho_b[i]) + " (row " +
                       std::to_string(i) + ") is not finite");
    if (rho_b[i] < lo - tol || rho_b[i] > hi + tol)
      throw InputError(name + ": policy output " + FormatValue(rho_b[i]) + " (row " +
                       std::to_string(i) + ") is outside [rho_b_min, rho_b_max] = [" +
                       FormatValue(lo) + ", " + FormatValue(hi) + "]");
  }
}

void CheckPolicyCompatible(const BufferPolicy& policy, const PlannerOptions& opts,
                           const std::string& name) {
  const std::vector<double>& off = policy.obs_positions_m();
  if (off.empty()) Mismatch(name, "obs_positions_m is empty");
  const double len = opts.length_m();
  for (std::size_t i = 0; i < off.size(); ++i) {
    if (!std::isfinite(off[i]))
      Mismatch(name, "obs_positions_m[" + std::to_string(i) + "] is not finite");
    if (std::abs(off[i]) > len)
      Mismatch(name, "obs_positions_m[" + std::to_string(i) + "] = " + FormatValue(off[i]) +
                         " m lies farther from any bottleneck than the corridor is long "
                         "(planner.end_m - planner.start_m = " + FormatValue(len) + " m)");
    if (i > 0 && !(off[i] > off[i - 1]))
      Mismatch(name, "obs_positions_m must be strictly increasing, got [" +
                         std::to_string(i - 1) + "] = " + FormatValue(off[i - 1]) + " and [" +
                         std::to_string(i) + "] = " + FormatValue(off[i]));
  }
  if (!(std::isfinite(policy.rho_b_min()) && std::isfinite(policy.rho_b_max()) &&
        policy.rho_b_min() > 0.0 && policy.rho_b_min() <= policy.rho_b_max()))
    Mismatch(name, "need 0 < rho_b_min <= rho_b_max, got " + FormatValue(policy.rho_b_min()) +
                       ", " + FormatValue(policy.rho_b_max()));
}

struct TorchPolicy::Impl {
  torch::jit::Module module;
};

TorchPolicy::TorchPolicy() : impl_(std::make_unique<Impl>()) {}
TorchPolicy::~TorchPolicy() = default;

std::unique_ptr<TorchPolicy> TorchPolicy::Load(const std::string& path) {
  std::unique_ptr<TorchPolicy> p(new TorchPolicy());
  p->path_ = path;
  // Refuse a corrupt archive before LibTorch allocates what its lengths claim
  // (policy_archive.h).
  CheckPolicyArchiveFile(path);
  try {
    p->impl_->module = torch::jit::load(path);
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot load TorchScript policy: " + FirstLine(e.what()));
  }
  torch::jit::Module& m = p->impl_->module;
  m.eval();
  if (!m.find_method("forward")) Mismatch(path, "no forward method");
  auto attr = [&](const char* name) -> c10::IValue {
    if (!m.hasattr(name)) Mismatch(path, std::string("missing attribute '") + name + "'");
    return m.attr(name);
  };
  const c10::IValue fv = attr("format_version");
  if (!fv.isInt()) Mismatch(path, "format_version must be an int, got " + fv.tagKind());
  p->format_version_ = static_cast<int>(fv.toInt());
  if (p->format_version_ != kPolicyFormatVersion)
    Mismatch(path, "unsupported format_version " + std::to_string(p->format_version_) +
                       " (this planner reads format_version " +
                       std::to_string(kPolicyFormatVersion) + ")");
  const c10::IValue ov = attr("obs_positions_m");
  if (!ov.isTensor()) Mismatch(path, "obs_positions_m must be a Tensor, got " + ov.tagKind());
  {
    torch::Tensor t = ov.toTensor();
    if (t.dim() != 1 || t.numel() < 1) {
      std::ostringstream os;
      os << "obs_positions_m must be a non-empty 1-D tensor, got shape " << t.sizes();
      Mismatch(path, os.str());
    }
    if (!t.is_floating_point()) t = t.to(torch::kFloat64);
    t = t.to(torch::kFloat64).contiguous();
    const double* d = t.data_ptr<double>();
    p->obs_positions_m_.assign(d, d + t.numel());
  }
  for (std::size_t i = 0; i < p->obs_positions_m_.size(); ++i) {
    const double o = p->obs_positions_m_[i];
    if (!std::isfinite(o))
      Mismatch(path, "obs_positions_m[" + std::to_string(i) + "] is not finite");
    if (i > 0 && !(o > p->obs_positions_m_[i - 1]))
      Mismatch(path, "obs_positions_m must be strictly increasing (sorted, no duplicates), "
                     "got [" + std::to_string(i - 1) + "] = " +
                         FormatValue(p->obs_positions_m_[i - 1]) + " and [" + std::to_string(i) +
                         "] = " + FormatValue(o));
  }
  auto number = [&](const char* name) {
    const c10::IValue v = attr(name);
    double d;
    if (v.isDouble()) {
      d = v.toDouble();
    } else if (v.isInt()) {
      d = static_cast<double>(v.toInt());
    } else {
      Mismatch(path, std::string(name) + " must be a float, got " + v.tagKind());
    }
    if (!std::isfinite(d)) Mismatch(path, std::string(name) + " is not finite");
    return d;
  };
  p->rho_b_min_ = number("rho_b_min");
  p->rho_b_max_ = number("rho_b_max");
  if (!(p->rho_b_min_ > 0.0 && p->rho_b_min_ <= p->rho_b_max_))
    Mismatch(path, "need 0 < rho_b_min <= rho_b_max, got rho_b_min = " + FormatValue(p->rho_b_min_) +
                       ", rho_b_max = " + FormatValue(p->rho_b_max_));
  auto text = [&](const char* name) {
    const c10::IValue v = attr(name);
    if (!v.isString()) Mismatch(path, std::string(name) + " must be a str, got " + v.tagKind());
    return v.toStringRef();
  };
  p->config_ = text("config");
  p->created_by_ = text("created_by");

  // Probe: uniform 0, 10 and 30 m/s at every observation point.
  const std::size_t dim = p->obs_positions_m_.size();
  std::vector<float> probe(3 * dim);
  const float speeds[3] = {0.0f, 10.0f, 30.0f};
  for (std::size_t b = 0; b < 3; ++b)
    for (std::size_t j = 0; j < dim; ++j) probe[b * dim + j] = speeds[b];
  const std::vector<double> out = Forward(m, probe.data(), 3, dim, path);
  try {
    CheckPolicyOutputs(out.data(), 3, p->rho_b_min_, p->rho_b_max_, path);
  } catch (const InputError& e) {
    Mismatch(path, std::string("probe input (uniform 0/10/30 m/s): ") + e.what());
  }
  return p;
}

void TorchPolicy::Query(const float* obs, std::size_t batch, double* rho_b) {
  ++queries_;
  const std::vector<double> out =
      Forward(impl_->module, obs, batch, obs_positions_m_.size(), path_);
  CheckPolicyOutputs(out.data(), batch, rho_b_min_, rho_b_max_, path_);
  std::copy(out.begin(), out.end(), rho_b);
}

void TorchPolicy::SetThreads(int threads) { at::set_num_threads(std::max(1, threads)); }

std::string TorchPolicy::Describe() const {
  std::ostringstream os;
  os << path_ << " (format_version " << format_version_ << ", " << obs_positions_m_.size()
     << " obs points " << obs_positions_m_.front() << ".." << obs_positions_m_.back()
     << " m, rho_b in [" << rho_b_min_ << ", " << rho_b_max_ << "] veh/m, created_by '"
     << created_by_ << "')";
  return os.str();
}

void WriteSyntheticPolicy(const std::string& path, const std::vector<double>& obs_positions_m,
                          double rho_b_min, double rho_b_max) {
  torch::jit::Module m("SyntheticBufferPolicy");
  m.register_attribute("format_version", c10::IntType::get(),
                       c10::IValue(static_cast<int64_t>(kPolicyFormatVersion)));
  m.register_attribute("obs_positions_m", c10::TensorType::get(),
                       torch::tensor(obs_positions_m, torch::kFloat64));
  m.register_attribute("rho_b_min", c10::FloatType::get(), c10::IValue(rho_b_min));
  m.register_attribute("rho_b_max", c10::FloatType::get(), c10::IValue(rho_b_max));
  m.register_attribute("config", c10::StringType::get(), c10::IValue(std::string("")));
  m.register_attribute("created_by", c10::StringType::get(),
                       c10::IValue(std::string("vsl planner synthetic policy")));
  m.define(R"JIT(
def forward(self, obs: Tensor) -> Tensor:
    mean = obs.mean(dim=1, keepdim=True)
    slope = (self.rho_b_min - self.rho_b_max) / 30.0
    return torch.clamp(self.rho_b_max + slope * mean, self.rho_b_min, self.rho_b_max)
)JIT");
  io::AtomicOutput out(path);
  try {
    m.save(out.temp_path());
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot save policy: " + FirstLine(e.what()));
  }
  out.Commit();
}

}  // namespace vsl::planner
