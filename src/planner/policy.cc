#include "src/planner/policy.h"

#include <ATen/Parallel.h>
#include <torch/script.h>

#include <cmath>
#include <sstream>

#include "src/planner/torchscript_contract.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

[[noreturn]] void Mismatch(const std::string& path, const std::string& what) {
  throw InputError(path + ": incompatible policy: " + what);
}

// Runs forward on obs [batch, dim] and returns the [batch] outputs as doubles; shape and
// exceptions are reported as InputError naming the policy file.
std::vector<double> Forward(torch::jit::Module& m, const float* obs, std::size_t batch,
                            std::size_t dim, const std::string& path) {
  c10::InferenceMode guard;
  torch::Tensor in = torch::from_blob(const_cast<float*>(obs),
                                      {static_cast<int64_t>(batch), static_cast<int64_t>(dim)},
                                      torch::TensorOptions().dtype(torch::kFloat32));
  c10::IValue out;
  try {
    out = m.forward({in});
  } catch (const std::exception& e) {
    Mismatch(path, "forward(obs[" + std::to_string(batch) + ", " + std::to_string(dim) +
                       "]) failed (obs dim mismatch? obs_dim must equal " + std::to_string(dim) +
                       ", obs_positions_m times obs_snapshots plus " +
                       "obs_actions): " + FirstLine(e.what()));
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

struct TorchPolicy::Impl {
  torch::jit::Module module;
};

TorchPolicy::TorchPolicy() : impl_(std::make_unique<Impl>()) {}
TorchPolicy::~TorchPolicy() = default;

std::unique_ptr<TorchPolicy> TorchPolicy::Load(const std::string& path) {
  std::unique_ptr<TorchPolicy> p(new TorchPolicy());
  p->path_ = path;
  ScriptContract c(path, "policy");
  p->format_version_ = static_cast<int>(c.Int("format_version"));
  if (p->format_version_ != kPolicyFormatVersion)
    c.Fail("unsupported format_version " + std::to_string(p->format_version_) +
           " (this planner reads format_version " + std::to_string(kPolicyFormatVersion) + ")");
  p->obs_positions_m_ = c.Vector("obs_positions_m");
  for (std::size_t i = 1; i < p->obs_positions_m_.size(); ++i)
    if (!(p->obs_positions_m_[i] > p->obs_positions_m_[i - 1]))
      c.Fail("obs_positions_m must be strictly increasing (sorted, no duplicates), got [" +
             std::to_string(i - 1) + "] = " + FormatValue(p->obs_positions_m_[i - 1]) + " and [" +
             std::to_string(i) + "] = " + FormatValue(p->obs_positions_m_[i]));
  p->rho_b_min_ = c.Number("rho_b_min");
  p->rho_b_max_ = c.Number("rho_b_max");
  if (!(p->rho_b_min_ > 0.0 && p->rho_b_min_ <= p->rho_b_max_))
    c.Fail("need 0 < rho_b_min <= rho_b_max, got rho_b_min = " + FormatValue(p->rho_b_min_) +
           ", rho_b_max = " + FormatValue(p->rho_b_max_));
  if (c.Has("rho_b_off_above")) {
    p->off_above_ = c.Number("rho_b_off_above");
    if (!(*p->off_above_ >= p->rho_b_min_ && *p->off_above_ < p->rho_b_max_))
      c.Fail("need rho_b_min <= rho_b_off_above < rho_b_max, got rho_b_off_above = " +
             FormatValue(*p->off_above_) + " with [" + FormatValue(p->rho_b_min_) + ", " +
             FormatValue(p->rho_b_max_) + "]");
  }
  // Observation memory (issue 27): absent in archives without it (one snapshot, no actions).
  if (c.Has("obs_snapshots") || c.Has("obs_actions")) {
    p->memory_.snapshots = static_cast<int>(c.Int("obs_snapshots"));
    p->memory_.actions = static_cast<int>(c.Int("obs_actions"));
    try {
      p->memory_.Validate("obs");
    } catch (const KeyError& e) {
      c.Fail(e.what());
    }
  }
  if (c.Has("obs_density")) p->density_ = c.Int("obs_density") != 0;
  if (c.Has("obs_zone")) p->zone_ = c.Int("obs_zone") != 0;
  p->config_ = c.String("config");
  p->created_by_ = c.String("created_by");
  p->impl_->module = c.module();
  torch::jit::Module& m = p->impl_->module;

  // Probe: uniform 0, 10 and 30 m/s at every observation point (and every memory slot).
  const std::size_t dim = p->input_dim();
  std::vector<float> probe(3 * dim);
  const float speeds[3] = {0.0f, 10.0f, 30.0f};
  for (std::size_t b = 0; b < 3; ++b)
    for (std::size_t j = 0; j < dim; ++j) probe[b * dim + j] = speeds[b];
  const std::vector<double> out = Forward(m, probe.data(), 3, dim, path);
  try {
    control::CheckPolicyOutputs(out.data(), 3, p->rho_b_min_, p->rho_b_max_, path);
  } catch (const InputError& e) {
    Mismatch(path, std::string("probe input (uniform 0/10/30 m/s): ") + e.what());
  }
  return p;
}

void TorchPolicy::Query(const float* obs, std::size_t batch, double* rho_b) {
  ++queries_;
  const std::vector<double> out = Forward(impl_->module, obs, batch, input_dim(), path_);
  control::CheckPolicyOutputs(out.data(), batch, rho_b_min_, rho_b_max_, path_);
  for (std::size_t i = 0; i < batch; ++i) rho_b[i] = control::RhoBOfAction(out[i], off_above_);
}

void TorchPolicy::SetThreads(int threads) { at::set_num_threads(std::max(1, threads)); }

std::string TorchPolicy::Describe() const {
  std::ostringstream os;
  os << path_ << " (format_version " << format_version_ << ", " << obs_positions_m_.size()
     << " obs points " << obs_positions_m_.front() << ".." << obs_positions_m_.back()
     << " m, rho_b in [" << rho_b_min_ << ", " << rho_b_max_ << "] veh/m";
  if (off_above_) os << ", off above " << *off_above_ << " veh/m";
  if (density_) os << ", speeds and densities";
  if (zone_) os << ", zone inputs";
  if (memory_.on()) os << ", " << memory_.Describe(row_width());
  os << ", created_by '" << created_by_ << "')";
  return os.str();
}

void WriteSyntheticPolicy(const std::string& path, const std::vector<double>& obs_positions_m,
                          double rho_b_min, double rho_b_max, std::optional<double> off_above,
                          control::MemoryLayout memory) {
  torch::jit::Module m("SyntheticBufferPolicy");
  m.register_attribute("format_version", c10::IntType::get(),
                       c10::IValue(static_cast<int64_t>(kPolicyFormatVersion)));
  m.register_attribute("obs_positions_m", c10::TensorType::get(),
                       torch::tensor(obs_positions_m, torch::kFloat64));
  m.register_attribute("rho_b_min", c10::FloatType::get(), c10::IValue(rho_b_min));
  m.register_attribute("rho_b_max", c10::FloatType::get(), c10::IValue(rho_b_max));
  if (off_above)
    m.register_attribute("rho_b_off_above", c10::FloatType::get(), c10::IValue(*off_above));
  if (memory.on()) {
    m.register_attribute("obs_snapshots", c10::IntType::get(),
                         c10::IValue(static_cast<int64_t>(memory.snapshots)));
    m.register_attribute("obs_actions", c10::IntType::get(),
                         c10::IValue(static_cast<int64_t>(memory.actions)));
  }
  m.register_attribute("config", c10::StringType::get(), c10::IValue(std::string("")));
  m.register_attribute("created_by", c10::StringType::get(),
                       c10::IValue(std::string("vsl planner synthetic policy")));
  m.define(R"JIT(
def forward(self, obs: Tensor) -> Tensor:
    mean = obs.mean(dim=1, keepdim=True)
    slope = (self.rho_b_min - self.rho_b_max) / 30.0
    return torch.clamp(self.rho_b_max + slope * mean, self.rho_b_min, self.rho_b_max)
)JIT");
  util::AtomicOutput out(path);
  try {
    m.save(out.temp_path());
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot save policy: " + FirstLine(e.what()));
  }
  out.Commit();
}

}  // namespace vsl::planner
