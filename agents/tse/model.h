// The frontier predictor of the TSE prediction module (paper, "Prediction Module",
// "Network Structure", Figure "prediction" (b)): a Transformer encoder (Vaswani et al.
// 2017, "Attention is all you need") over the INRIX segments.
//
// Tokens are the S segments. Token j's features are the normalized speeds of segments
// j - k .. j + k over the H snapshots of the window (k = neighbor_segments; the road ends
// replicate the edge segment) and the normalized time of day:
//     x_j = [ (v[h, j + o] - speed_mean) / speed_std  for o in -k..k, h in 0..H-1,
//             (tod - tod_mean) / tod_std ]                      (F = (2k + 1) H + 1)
// "Input Embedding": e_j = W_e x_j + b_e + PE(j), PE the sinusoidal positional encoding of
// the segment index (Vaswani eq. 3.5: PE(j, 2i) = sin(j / 10000^(2i/D)), PE(j, 2i+1) =
// cos(...)), then dropout. Each of `layers` post-norm encoder layers (Vaswani section 3.1):
//     a = MultiHead(h)            heads of width D / heads, softmax(Q K^T / sqrt(D/heads)) V
//     h = LayerNorm(h + Dropout(W_o a))
//     f = W_2 ReLU(W_1 h + b_1) + b_2                  (position-wise feed-forward, ffn_dim)
//     h = LayerNorm(h + Dropout(f))
// Output: one logit per segment, w_o^T h_j + b_o ("a binary vector, mirroring the length of
// the INRIX input"); sigmoid(logit_j) = P(segment j is the congested side of a frontier
// horizon_s after the newest snapshot). The normalization constants live in the module
// (buffers) and come from the training split.
//
// The layers are written out (no torch::nn::TransformerEncoder) so that the TorchScript
// export (export.h) can repeat them operation by operation; LayerNorm eps 1e-5.
#ifndef VSL_AGENTS_TSE_MODEL_H_
#define VSL_AGENTS_TSE_MODEL_H_

#include <torch/torch.h>

#include <string>
#include <vector>

#include "agents/tse/options.h"

namespace vsl::agents {

struct TseNormalization {
  double speed_mean_mps = 20.0, speed_std_mps = 10.0;
  double tod_mean_s = 27000.0, tod_std_s = 1800.0;
};

struct EncoderLayer {
  torch::nn::Linear wq{nullptr}, wk{nullptr}, wv{nullptr}, wo{nullptr};
  torch::nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  torch::nn::Linear ff1{nullptr}, ff2{nullptr};
};

class FrontierTransformerImpl : public torch::nn::Module {
 public:
  FrontierTransformerImpl(const TseModelOptions& o, int segments, int history_steps);
  // speed [B, H, S] (m/s), time_of_day_s [B] -> logits [B, S].
  torch::Tensor forward(const torch::Tensor& speed, const torch::Tensor& time_of_day_s);
  // The token features x [B, S, F] (normalized).
  torch::Tensor Features(const torch::Tensor& speed, const torch::Tensor& time_of_day_s) const;
  void SetNormalization(const TseNormalization& n);
  TseNormalization normalization() const;

  const TseModelOptions& options() const { return opts_; }
  int segments() const { return segments_; }
  int history_steps() const { return history_steps_; }
  int feature_dim() const { return (2 * opts_.neighbor_segments + 1) * history_steps_ + 1; }
  const torch::nn::Linear& embed() const { return embed_; }
  const std::vector<EncoderLayer>& encoder() const { return layers_; }
  const torch::nn::Linear& head() const { return head_; }
  const torch::Tensor& positional_encoding() const { return pos_enc_; }

 private:
  TseModelOptions opts_;
  int segments_, history_steps_;
  torch::nn::Linear embed_{nullptr};
  std::vector<EncoderLayer> layers_;
  torch::nn::Linear head_{nullptr};
  torch::Tensor pos_enc_;  // [S, D] buffer
  torch::Tensor norm_;     // [4] buffer: speed mean, speed std, tod mean, tod std
};
TORCH_MODULE(FrontierTransformer);

}  // namespace vsl::agents

#endif  // VSL_AGENTS_TSE_MODEL_H_
