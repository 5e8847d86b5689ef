#include "agents/export.h"

#include <torch/script.h>

#include <sstream>

#include "agents/checkpoint.h"
#include "agents/policy.h"
#include "agents/run_dir.h"
#include "envs/env_config.h"
#include "src/io/config.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

torch::Tensor Frozen(const torch::Tensor& t) { return t.detach().clone().contiguous(); }

// TorchScript source of forward(); the arithmetic mirrors ActorCriticImpl::NormalizeObs,
// ActionMean and Squash operation by operation so the outputs agree to float rounding.
std::string ForwardSource(const ActorCriticImpl& p) {
  const bool tanh = p.options().activation == "tanh";
  std::ostringstream s;
  s << "def forward(self, obs: Tensor) -> Tensor:\n"
    << "    assert obs.dim() == 2 and obs.size(1) == self.obs_mean.size(0), "
       "'obs must be [B, obs_dim]'\n"
    << "    x = torch.clamp((obs.float() - self.obs_mean) / self.obs_std, -self.obs_clip, "
       "self.obs_clip)\n";
  for (size_t k = 0; k < p.actor_layers().size(); ++k) {
    s << "    x = torch." << (tanh ? "tanh" : "relu") << "(torch.linear(x, self.actor_l" << k
      << "_weight, self.actor_l" << k << "_bias))\n";
  }
  s << "    u = torch.linear(x, self.mean_head_weight, self.mean_head_bias)\n"
    << "    half = 0.5 * (self.rho_b_max - self.rho_b_min)\n"
    << "    a = self.rho_b_min + half * (torch.tanh(u) + 1.0)\n"
    << "    return torch.clamp(a, self.rho_b_min, self.rho_b_max)\n";
  return s.str();
}

}  // namespace

void TorchScriptExporter::Export(const ExportInput& in, const std::string& out_path) {
  if (!in.policy) throw std::invalid_argument("TorchScriptExporter: no policy");
  const ActorCriticImpl& p = *in.policy;
  const int n = static_cast<int>(in.obs_positions_m.size()) * (in.obs_density ? 2 : 1) +
                (in.obs_zone ? static_cast<int>(envs::kZoneInputsPerRow) : 0);
  if (in.obs_snapshots < 1 || in.obs_actions < 0 ||
      in.obs_snapshots * n + in.obs_actions != p.obs_dim())
    throw InputError("export: obs_positions_m has " + std::to_string(n) + " entries with " +
                     std::to_string(in.obs_snapshots) + " snapshots and " +
                     std::to_string(in.obs_actions) + " actions of memory, the policy takes " +
                     std::to_string(p.obs_dim()));
  if (!(in.rho_b_max > in.rho_b_min)) throw InputError("export: rho_b_max must be > rho_b_min");
  if (in.rho_b_off_above &&
      !(*in.rho_b_off_above >= in.rho_b_min && *in.rho_b_off_above < in.rho_b_max))
    throw InputError("export: rho_b_off_above must lie in [rho_b_min, rho_b_max)");
  torch::NoGradGuard no_grad;
  torch::jit::Module m("VslPolicy");
  for (size_t k = 0; k < p.actor_layers().size(); ++k) {
    const auto& l = p.actor_layers()[k];
    m.register_parameter("actor_l" + std::to_string(k) + "_weight", Frozen(l->weight), false);
    m.register_parameter("actor_l" + std::to_string(k) + "_bias", Frozen(l->bias), false);
  }
  m.register_parameter("mean_head_weight", Frozen(p.mean_head()->weight), false);
  m.register_parameter("mean_head_bias", Frozen(p.mean_head()->bias), false);
  m.register_buffer("obs_mean", Frozen(p.obs_rms()->mean_f32()));
  m.register_buffer("obs_std", Frozen(p.obs_rms()->std_f32()));
  torch::Tensor positions =
      torch::empty({static_cast<int64_t>(in.obs_positions_m.size())}, torch::kFloat64);
  std::copy(in.obs_positions_m.begin(), in.obs_positions_m.end(), positions.data_ptr<double>());
  m.register_attribute("format_version", c10::IntType::get(), c10::IValue(kPolicyFormatVersion));
  m.register_attribute("obs_positions_m", c10::TensorType::get(), positions);
  m.register_attribute("rho_b_min", c10::FloatType::get(), c10::IValue(in.rho_b_min));
  m.register_attribute("rho_b_max", c10::FloatType::get(), c10::IValue(in.rho_b_max));
  if (in.rho_b_off_above)
    m.register_attribute("rho_b_off_above", c10::FloatType::get(),
                         c10::IValue(*in.rho_b_off_above));
  if (in.obs_density)  // absent without the density channel: old archives
    m.register_attribute("obs_density", c10::IntType::get(), c10::IValue(int64_t{1}));
  if (in.obs_zone)  // absent without the zone inputs: old archives
    m.register_attribute("obs_zone", c10::IntType::get(), c10::IValue(int64_t{1}));
  const bool memory = in.obs_snapshots > 1 || in.obs_actions > 0;
  if (memory) {  // absent without memory: old archives
    m.register_attribute("obs_snapshots", c10::IntType::get(),
                         c10::IValue(static_cast<int64_t>(in.obs_snapshots)));
    m.register_attribute("obs_actions", c10::IntType::get(),
                         c10::IValue(static_cast<int64_t>(in.obs_actions)));
  }
  if (memory || in.obs_zone) {
    // Without the zone inputs the text is the one archives carried before them.
    const std::string row = in.obs_zone
                                ? "speeds, then densities with obs_density, then the zone inputs "
                                  "q_cap_hat (veh/s), rho_zone (veh/m) with obs_zone"
                                : "speeds, then densities with obs_density";
    const std::string layout = memory
                                   ? "[obs_t, obs_t-1, ..., obs_t-K+1 (each at obs_positions_m; " +
                                         row + "), rho_b_t-1, ..., rho_b_t-A]"
                                   : "[obs_t (at obs_positions_m; " + row + ")]";
    m.register_attribute("obs_layout", c10::StringType::get(), c10::IValue(layout));
  }
  m.register_attribute("obs_clip", c10::FloatType::get(), c10::IValue(p.options().obs_clip));
  m.register_attribute("config", c10::StringType::get(), c10::IValue(in.config));
  m.register_attribute("created_by", c10::StringType::get(), c10::IValue(in.created_by));
  m.define(ForwardSource(p));
  m.eval();
  std::ostringstream os(std::ios::binary);
  m.save(os);
  util::WriteFileAtomic(out_path, os.str());
}

std::string ResolveCheckpointPath(const std::string& path) {
  return ResolveCheckpoint(path, "--checkpoint");
}

ExportInput LoadExportInput(const std::string& checkpoint_path, const std::string& created_by) {
  CheckpointReader reader(checkpoint_path);
  ExportInput in;
  in.policy = reader.MakePolicy().ptr();
  in.obs_positions_m = reader.arch().obs_positions_m;
  in.rho_b_min = reader.arch().action_low;
  in.rho_b_max = reader.arch().action_high;
  in.config = reader.state().config_text;
  in.created_by = created_by;
  // "Off" (issue 26): the training config's [action] says whether the range includes it.
  const io::Config cfg = io::Config::FromString(in.config, checkpoint_path + ": config");
  if (auto o = cfg.root().GetTable("observation")) {
    in.obs_snapshots = o->GetInt32("memory_snapshots", 1);
    in.obs_actions = o->GetInt32("memory_actions", 0);
    in.obs_density = o->GetBool("density_channel", false);
  }
  if (auto pl = cfg.root().GetTable("planner")) in.obs_zone = pl->GetBool("zone_inputs", false);
  if (auto a = cfg.root().GetTable("action")) {
    const double band = a->GetDouble("off_band_veh_per_m", 0.0);
    if (band > 0.0) {
      in.rho_b_off_above =
          a->GetDouble("rho_b_max_veh_per_m", envs::ActionOptions{}.rho_b_max_veh_per_m);
      const double top = *in.rho_b_off_above + band;  // envs::ActionOptions::High
      if (top != in.rho_b_max)
        throw InputError(checkpoint_path + ": action.rho_b_max_veh_per_m + off_band_veh_per_m = " +
                         FormatValue(top) + " of its config is not the checkpoint's action " +
                         "range top " + FormatValue(in.rho_b_max));
    }
  }
  return in;
}

}  // namespace vsl::agents
