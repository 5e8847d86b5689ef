#include "agents/tse/export.h"

#include <torch/script.h>

#include <cmath>
#include <cstdio>
#include <sstream>

#include "agents/tse/checkpoint.h"
#include "agents/tse/model.h"
#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

torch::Tensor Frozen(const torch::Tensor& t) { return t.detach().clone().contiguous(); }

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

// TorchScript source of forward(); mirrors FrontierTransformerImpl::Features and forward
// (eval mode: dropout is the identity) operation by operation.
std::string ForwardSource(const FrontierTransformerImpl& m) {
  const TseModelOptions& o = m.options();
  const int k = o.neighbor_segments, d = o.d_model, nh = o.heads, dh = d / nh;
  std::ostringstream s;
  s << "def forward(self, speed: Tensor, time_of_day_s: Tensor) -> Tensor:\n"
    << "    assert speed.dim() == 3 and speed.size(1) == self.history_steps and speed.size(2) == "
       "self.pos_enc.size(0), 'speed must be [B, history_steps, S] (S = segment_position_m)'\n"
    << "    assert time_of_day_s.dim() == 1 and time_of_day_s.size(0) == speed.size(0), "
       "'time_of_day_s must be [B]'\n"
    << "    B = speed.size(0)\n"
    << "    H = speed.size(1)\n"
    << "    S = speed.size(2)\n"
    << "    v = ((speed.float() - self.speed_mean) / self.speed_std).transpose(1, 2)\n";
  std::string feats;
  if (k > 0) {
    s << "    first = v[:, 0:1, :].expand([B, " << k << ", H])\n"
      << "    last = v[:, S - 1:S, :].expand([B, " << k << ", H])\n"
      << "    p = torch.cat([first, v, last], 1)\n";
    for (int off = 0; off <= 2 * k; ++off)
      feats += "p[:, " + std::to_string(off) + ":" + std::to_string(off) + " + S, :], ";
  } else {
    feats = "v, ";
  }
  s << "    t = ((time_of_day_s.float() - self.tod_mean) / self.tod_std).view([B, 1, 1])"
       ".expand([B, S, 1])\n"
    << "    x = torch.cat([" << feats << "t], 2)\n"
    << "    h = torch.linear(x, self.embed_weight, self.embed_bias) + self.pos_enc\n";
  const std::string scale = Num(1.0 / std::sqrt(static_cast<double>(dh)));
  for (int l = 0; l < o.layers; ++l) {
    const std::string p = "self.l" + std::to_string(l) + "_";
    auto lin = [&](const std::string& x, const std::string& w) {
      return "torch.linear(" + x + ", " + p + w + "_weight, " + p + w + "_bias)";
    };
    const std::string split = ".view([B, S, " + std::to_string(nh) + ", " + std::to_string(dh) +
                              "]).transpose(1, 2)";
    s << "    q = " << lin("h", "wq") << split << "\n"
      << "    k = " << lin("h", "wk") << split << "\n"
      << "    vv = " << lin("h", "wv") << split << "\n"
      << "    att = torch.softmax(torch.matmul(q, k.transpose(-2, -1)) * " << scale << ", -1)\n"
      << "    a = torch.matmul(att, vv).transpose(1, 2).reshape([B, S, " << d << "])\n"
      << "    h = torch.layer_norm(h + " << lin("a", "wo") << ", [" << d << "], " << p
      << "ln1_weight, " << p << "ln1_bias, 1e-05)\n"
      << "    f = " << lin("torch.relu(" + lin("h", "ff1") + ")", "ff2") << "\n"
      << "    h = torch.layer_norm(h + f, [" << d << "], " << p << "ln2_weight, " << p
      << "ln2_bias, 1e-05)\n";
  }
  s << "    return torch.sigmoid(torch.linear(h, self.head_weight, self.head_bias).squeeze(2))\n";
  return s.str();
}

}  // namespace

void ExportTsePredictor(const std::string& checkpoint_path, const std::string& out_path,
                        const std::string& created_by) {
  TseCheckpointReader r(checkpoint_path);
  FrontierTransformer net = r.MakeModel();
  net->eval();
  const TseContract& c = r.contract();
  torch::NoGradGuard ng;
  torch::jit::Module m("VslTsePredictor");
  auto param = [&](const std::string& name, const torch::Tensor& t) {
    m.register_parameter(name, Frozen(t), false);
  };
  param("embed_weight", net->embed()->weight);
  param("embed_bias", net->embed()->bias);
  for (size_t l = 0; l < net->encoder().size(); ++l) {
    const EncoderLayer& L = net->encoder()[l];
    const std::string p = "l" + std::to_string(l) + "_";
    const std::pair<const char*, const torch::nn::Linear*> lins[] = {
        {"wq", &L.wq}, {"wk", &L.wk}, {"wv", &L.wv}, {"wo", &L.wo}, {"ff1", &L.ff1}, {"ff2", &L.ff2}};
    for (const auto& [n, lin] : lins) {
      param(p + n + "_weight", (*lin)->weight);
      param(p + n + "_bias", (*lin)->bias);
    }
    param(p + "ln1_weight", L.ln1->weight);
    param(p + "ln1_bias", L.ln1->bias);
    param(p + "ln2_weight", L.ln2->weight);
    param(p + "ln2_bias", L.ln2->bias);
  }
  param("head_weight", net->head()->weight);
  param("head_bias", net->head()->bias);
  m.register_buffer("pos_enc", Frozen(net->positional_encoding()));
  const TseNormalization nz = net->normalization();
  auto fattr = [&](const char* n, double v) {
    m.register_attribute(n, c10::FloatType::get(), c10::IValue(v));
  };
  auto iattr = [&](const char* n, int64_t v) {
    m.register_attribute(n, c10::IntType::get(), c10::IValue(v));
  };
  fattr("speed_mean", nz.speed_mean_mps);
  fattr("speed_std", nz.speed_std_mps);
  fattr("tod_mean", nz.tod_mean_s);
  fattr("tod_std", nz.tod_std_s);
  iattr("format_version", kTsePredictorFormatVersion);
  m.register_attribute("segment_position_m", c10::TensorType::get(),
                       torch::tensor(c.segment_position_m, torch::kFloat64));
  iattr("history_steps", c.history_steps);
  fattr("step_s", c.step_s);
  fattr("horizon_s", c.horizon_s);
  fattr("threshold", r.arch().threshold);
  fattr("congested_speed_mps", c.congested_speed_mps);
  fattr("min_speed_drop_mps", c.min_speed_drop_mps);
  fattr("fill_max_match_distance_m", c.fill.max_match_distance_m);
  fattr("fill_new_frontier_speed_mps", c.fill.new_frontier_speed_mps);
  m.register_attribute("fill_vanish", c10::StringType::get(),
                       c10::IValue(std::string(c.fill.vanish == tse::VanishMode::kDissolve
                                                   ? "dissolve"
                                                   : "hold")));
  iattr("d_model", r.arch().d_model);
  iattr("heads", r.arch().heads);
  iattr("layers", r.arch().layers);
  m.register_attribute("config", c10::StringType::get(), c10::IValue(r.state().config_text));
  m.register_attribute("created_by", c10::StringType::get(), c10::IValue(created_by));
  m.define(ForwardSource(*net));
  m.eval();
  std::ostringstream os(std::ios::binary);
  m.save(os);
  util::WriteFileAtomic(out_path, os.str());
}

}  // namespace vsl::agents
