#include "agents/tse/model.h"

#include <cmath>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

// Sinusoidal positional encoding (Vaswani et al. 2017, section 3.5).
torch::Tensor PositionalEncoding(int positions, int d) {
  torch::Tensor pe = torch::zeros({positions, d}, torch::kFloat32);
  auto a = pe.accessor<float, 2>();
  for (int p = 0; p < positions; ++p) {
    for (int i = 0; i < d; ++i) {
      const double rate = std::pow(10000.0, -static_cast<double>(2 * (i / 2)) / d);
      a[p][i] = static_cast<float>(i % 2 == 0 ? std::sin(p * rate) : std::cos(p * rate));
    }
  }
  return pe;
}

}  // namespace

FrontierTransformerImpl::FrontierTransformerImpl(const TseModelOptions& o, int segments,
                                                 int history_steps)
    : opts_(o), segments_(segments), history_steps_(history_steps) {
  o.Validate();
  if (segments < 2 || history_steps < 1)
    throw InputError("tse model: needs >= 2 segments and >= 1 history step");
  const int d = o.d_model;
  embed_ = register_module("embed", torch::nn::Linear(feature_dim(), d));
  for (int l = 0; l < o.layers; ++l) {
    EncoderLayer L;
    const std::string p = "l" + std::to_string(l) + "_";
    L.wq = register_module(p + "wq", torch::nn::Linear(d, d));
    L.wk = register_module(p + "wk", torch::nn::Linear(d, d));
    L.wv = register_module(p + "wv", torch::nn::Linear(d, d));
    L.wo = register_module(p + "wo", torch::nn::Linear(d, d));
    L.ln1 = register_module(p + "ln1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
    L.ln2 = register_module(p + "ln2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
    L.ff1 = register_module(p + "ff1", torch::nn::Linear(d, o.ffn_dim));
    L.ff2 = register_module(p + "ff2", torch::nn::Linear(o.ffn_dim, d));
    layers_.push_back(L);
  }
  head_ = register_module("head", torch::nn::Linear(d, 1));
  pos_enc_ = register_buffer("pos_enc", PositionalEncoding(segments, d));
  norm_ = register_buffer("norm", torch::tensor({20.0f, 10.0f, 27000.0f, 1800.0f}));
}

void FrontierTransformerImpl::SetNormalization(const TseNormalization& n) {
  torch::NoGradGuard ng;
  norm_.copy_(torch::tensor({static_cast<float>(n.speed_mean_mps), static_cast<float>(n.speed_std_mps),
                             static_cast<float>(n.tod_mean_s), static_cast<float>(n.tod_std_s)}));
}

TseNormalization FrontierTransformerImpl::normalization() const {
  const torch::Tensor c = norm_.to(torch::kFloat64).contiguous();
  const double* p = c.data_ptr<double>();
  return TseNormalization{p[0], p[1], p[2], p[3]};
}

torch::Tensor FrontierTransformerImpl::Features(const torch::Tensor& speed,
                                                const torch::Tensor& tod) const {
  const int64_t b = speed.size(0), h = history_steps_, s = segments_;
  const int k = opts_.neighbor_segments;
  torch::Tensor v = (speed.to(torch::kFloat32) - norm_[0]) / norm_[1];  // [B, H, S]
  v = v.transpose(1, 2);                                                  // [B, S, H]
  std::vector<torch::Tensor> parts;
  if (k > 0) {
    const torch::Tensor first = v.slice(1, 0, 1).expand({b, k, h});
    const torch::Tensor last = v.slice(1, s - 1, s).expand({b, k, h});
    const torch::Tensor padded = torch::cat({first, v, last}, 1);
    for (int o = 0; o <= 2 * k; ++o) parts.push_back(padded.slice(1, o, o + s));
  } else {
    parts.push_back(v);
  }
  const torch::Tensor t = ((tod.to(torch::kFloat32) - norm_[2]) / norm_[3]).view({b, 1, 1}).expand({b, s, 1});
  parts.push_back(t);
  return torch::cat(parts, 2);
}

torch::Tensor FrontierTransformerImpl::forward(const torch::Tensor& speed,
                                               const torch::Tensor& tod) {
  const int64_t b = speed.size(0), s = segments_, d = opts_.d_model, nh = opts_.heads;
  const int64_t dh = d / nh;
  const double p = opts_.dropout;
  const bool train = is_training();
  torch::Tensor hdn = embed_->forward(Features(speed, tod)) + pos_enc_;
  hdn = torch::dropout(hdn, p, train);
  const double scale = 1.0 / std::sqrt(static_cast<double>(dh));
  for (EncoderLayer& L : layers_) {
    const torch::Tensor q = L.wq->forward(hdn).view({b, s, nh, dh}).transpose(1, 2);
    const torch::Tensor kk = L.wk->forward(hdn).view({b, s, nh, dh}).transpose(1, 2);
    const torch::Tensor vv = L.wv->forward(hdn).view({b, s, nh, dh}).transpose(1, 2);
    const torch::Tensor att = torch::softmax(torch::matmul(q, kk.transpose(-2, -1)) * scale, -1);
    const torch::Tensor a = torch::matmul(att, vv).transpose(1, 2).reshape({b, s, d});
    hdn = L.ln1->forward(hdn + torch::dropout(L.wo->forward(a), p, train));
    const torch::Tensor f = L.ff2->forward(torch::relu(L.ff1->forward(hdn)));
    hdn = L.ln2->forward(hdn + torch::dropout(f, p, train));
  }
  return head_->forward(hdn).squeeze(2);
}

}  // namespace vsl::agents
