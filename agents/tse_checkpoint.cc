#include "agents/tse_checkpoint.h"

#include <ATen/core/ivalue.h>
#include <torch/serialize/output-archive.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "src/model/input_error.h"

namespace vsl::agents {
namespace {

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

std::string SerializeTseCheckpoint(const TseModelOptions& arch, const TseContract& c,
                                   const FrontierTransformerImpl& model,
                                   const torch::optim::Optimizer* optimizer,
                                   const TseCheckpointState& st) {
  torch::serialize::OutputArchive a;
  WriteInt(a, "vsl_tse_checkpoint_format", kTseCheckpointFormat);
  {
    torch::serialize::OutputArchive m;
    model.save(m);
    a.write("model", m);
  }
  if (optimizer) {
    torch::serialize::OutputArchive o;
    optimizer->save(o);
    a.write("optimizer", o);
  }
  WriteInt(a, "arch_d_model", arch.d_model);
  WriteInt(a, "arch_heads", arch.heads);
  WriteInt(a, "arch_layers", arch.layers);
  WriteInt(a, "arch_ffn_dim", arch.ffn_dim);
  WriteDouble(a, "arch_dropout", arch.dropout);
  WriteInt(a, "arch_neighbor_segments", arch.neighbor_segments);
  WriteDouble(a, "arch_threshold", arch.threshold);
  a.write("contract_segment_position_m", torch::tensor(c.segment_position_m, torch::kFloat64));
  WriteInt(a, "contract_history_steps", c.history_steps);
  WriteDouble(a, "contract_step_s", c.step_s);
  WriteDouble(a, "contract_horizon_s", c.horizon_s);
  WriteDouble(a, "contract_congested_speed_mps", c.congested_speed_mps);
  WriteDouble(a, "contract_min_speed_drop_mps", c.min_speed_drop_mps);
  WriteDouble(a, "contract_fill_max_match_distance_m", c.fill.max_match_distance_m);
  WriteDouble(a, "contract_fill_new_frontier_speed_mps", c.fill.new_frontier_speed_mps);
  WriteInt(a, "contract_fill_vanish", c.fill.vanish == tse::VanishMode::kDissolve ? 1 : 0);
  WriteInt(a, "epoch", st.epoch);
  WriteInt(a, "step", st.step);
  WriteDouble(a, "best_f1", st.best_f1);
  WriteInt(a, "best_epoch", st.best_epoch);
  WriteDouble(a, "wall_s", st.wall_s);
  if (st.shuffle_rng_state.defined()) a.write("shuffle_rng_state", st.shuffle_rng_state);
  if (st.default_rng_state.defined()) a.write("default_rng_state", st.default_rng_state);
  WriteString(a, "config", st.config_text);
  std::ostringstream os(std::ios::binary);
  a.save_to(os);
  return os.str();
}

TseCheckpointReader::TseCheckpointReader(const std::string& path) : path_(path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": cannot read TSE checkpoint");
  }
  try {
    archive_.load_from(path);
  } catch (const c10::Error& e) {
    throw InputError(path + ": not a torch archive: " + e.what_without_backtrace());
  }
  std::string field;
  try {
    c10::IValue v;
    if (!archive_.try_read("vsl_tse_checkpoint_format", v) || !v.isInt())
      throw InputError(path + ": not a vsl TSE checkpoint (no vsl_tse_checkpoint_format)");
    if (v.toInt() != kTseCheckpointFormat)
      throw InputError(path + ": TSE checkpoint format " + std::to_string(v.toInt()) +
                       " is not supported (expected " + std::to_string(kTseCheckpointFormat) + ")");
    auto iv = [&](const char* k) {
      field = k;
      c10::IValue x;
      archive_.read(k, x);
      return x;
    };
    auto tensor = [&](const char* k) {
      field = k;
      torch::Tensor t;
      archive_.read(k, t);
      return t;
    };
    arch_.d_model = static_cast<int>(iv("arch_d_model").toInt());
    arch_.heads = static_cast<int>(iv("arch_heads").toInt());
    arch_.layers = static_cast<int>(iv("arch_layers").toInt());
    arch_.ffn_dim = static_cast<int>(iv("arch_ffn_dim").toInt());
    arch_.dropout = iv("arch_dropout").toDouble();
    arch_.neighbor_segments = static_cast<int>(iv("arch_neighbor_segments").toInt());
    arch_.threshold = iv("arch_threshold").toDouble();
    const torch::Tensor pos = tensor("contract_segment_position_m").to(torch::kFloat64).contiguous();
    contract_.segment_position_m.assign(pos.data_ptr<double>(), pos.data_ptr<double>() + pos.numel());
    contract_.history_steps = static_cast<int>(iv("contract_history_steps").toInt());
    contract_.step_s = iv("contract_step_s").toDouble();
    contract_.horizon_s = iv("contract_horizon_s").toDouble();
    contract_.congested_speed_mps = iv("contract_congested_speed_mps").toDouble();
    contract_.min_speed_drop_mps = iv("contract_min_speed_drop_mps").toDouble();
    contract_.fill.max_match_distance_m = iv("contract_fill_max_match_distance_m").toDouble();
    contract_.fill.new_frontier_speed_mps = iv("contract_fill_new_frontier_speed_mps").toDouble();
    {
      // Optional (absent in the first checkpoints): "hold", the default.
      c10::IValue x;
      contract_.fill.vanish = archive_.try_read("contract_fill_vanish", x) && x.isInt() &&
                                      x.toInt() == 1
                                  ? tse::VanishMode::kDissolve
                                  : tse::VanishMode::kHold;
    }
    state_.epoch = iv("epoch").toInt();
    state_.step = iv("step").toInt();
    state_.best_f1 = iv("best_f1").toDouble();
    state_.best_epoch = iv("best_epoch").toInt();
    state_.wall_s = iv("wall_s").toDouble();
    field = "shuffle_rng_state";
    archive_.try_read("shuffle_rng_state", state_.shuffle_rng_state);
    field = "default_rng_state";
    archive_.try_read("default_rng_state", state_.default_rng_state);
    state_.config_text = iv("config").toStringRef();
    arch_.Validate();
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": TSE checkpoint entry '" + field + "' is missing or malformed");
  }
}

FrontierTransformer TseCheckpointReader::MakeModel() {
  FrontierTransformer m(arch_, static_cast<int>(contract_.segment_position_m.size()),
                        contract_.history_steps);
  LoadModel(*m);
  return m;
}

void TseCheckpointReader::LoadModel(FrontierTransformerImpl& model) {
  try {
    torch::serialize::InputArchive m;
    archive_.read("model", m);
    model.load(m);
  } catch (const c10::Error& e) {
    throw InputError(path_ + ": TSE checkpoint 'model' does not fit the architecture: " +
                     e.what_without_backtrace());
  }
}

void TseCheckpointReader::LoadOptimizer(torch::optim::Optimizer& optimizer) {
  try {
    torch::serialize::InputArchive o;
    archive_.read("optimizer", o);
    optimizer.load(o);
  } catch (const c10::Error& e) {
    throw InputError(path_ + ": TSE checkpoint 'optimizer' cannot be loaded: " +
                     e.what_without_backtrace());
  }
}

}  // namespace vsl::agents
