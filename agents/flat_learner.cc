#include "agents/flat_learner.h"

#include <ATen/CPUGeneratorImpl.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>

namespace vsl::agents {
namespace {

constexpr float kHalfLog2PiF = 0.91893853320467274178f;  // 0.5 * log(2 pi)
constexpr int kLane = 16;                                // minibatch padding (vector width)

// exp(y) - 1 and 2^k for y = k ln2 + r, |r| <= ln2/2 (Cody-Waite: ln2 = hi + lo, hi with few
// bits so k * hi is exact); expm1(r) by its Taylor polynomial to r^7 (truncation < 0.3 ulp
// on |r| <= 0.347). Only +, -, * and bit operations: the same bits scalar or vectorised.
struct Reduced {
  float p;  // expm1(r)
  float s;  // 2^k
};
inline Reduced Reduce(float y) {
  constexpr float kInvLn2 = 1.44269504088896341f;
  constexpr float kLn2Hi = 0.693145751953125f;
  constexpr float kLn2Lo = 1.42860682030941723212e-6f;
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23: adding it rounds to an integer
  const float kf = (y * kInvLn2 + kRound) - kRound;
  const float r = (y - kf * kLn2Hi) - kf * kLn2Lo;
  const float p =
      r * (1.0f + r * (0.5f + r * (1.0f / 6 +
                                   r * (1.0f / 24 +
                                        r * (1.0f / 120 + r * (1.0f / 720 + r * (1.0f / 5040)))))));
  const int32_t bits = (static_cast<int32_t>(kf) + 127) << 23;
  float s;
  std::memcpy(&s, &bits, sizeof s);
  return {p, s};
}

// exp(y), y clamped to [-87, 88] (normal results; beyond them r would not matter here).
inline float FlatExp(float y) {
  y = y < -87.0f ? -87.0f : (y > 88.0f ? 88.0f : y);
  const Reduced q = Reduce(y);
  return q.s * (q.p + 1.0f);
}

// b^n by squaring (exact operations: the same on every CPU, unlike a libm pow).
double PowInt(double b, int64_t n) {
  double r = 1.0;
  while (n > 0) {
    if (n & 1) r *= b;
    b *= b;
    n >>= 1;
  }
  return r;
}

// Eight floats as one GCC vector: the avx2 clone maps it to a ymm register, the baseline one
// to two xmm registers; each lane's operations (and so its bits) are the same.
// (The helpers are inlined: a V8 never crosses a call, so GCC's note that passing it by
// value differs between AVX and non-AVX ABIs does not apply.)
#pragma GCC diagnostic ignored "-Wpsabi"
typedef float V8 __attribute__((vector_size(32)));
inline V8 Load(const float* p) {
  V8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store(float* p, V8 v) { std::memcpy(p, &v, sizeof v); }
inline V8 Splat(float c) { return V8{c, c, c, c, c, c, c, c}; }
typedef int32_t I8 __attribute__((vector_size(32)));
inline I8 SplatI(int32_t c) { return I8{c, c, c, c, c, c, c, c}; }
inline I8 AsI(V8 v) {
  I8 r;
  std::memcpy(&r, &v, sizeof r);
  return r;
}
inline V8 AsF(I8 v) {
  V8 r;
  std::memcpy(&r, &v, sizeof r);
  return r;
}
// Lane-wise m ? a : b for a mask m of all-ones / all-zeros lanes.
inline V8 Select(I8 m, V8 a, V8 b) { return AsF((AsI(a) & m) | (AsI(b) & ~m)); }

// tanh of eight floats: tanh(a) = e / (e + 2), e = expm1(2a) = 2^k (expm1(r) + 1) - 1 with
// 2a = k ln2 + r (Cody-Waite: ln2 = hi + lo, hi with few bits so k hi is exact), expm1(r)
// by its Taylor polynomial to r^7 (truncation < 0.3 ulp on |r| <= ln2/2); |x| is clamped
// at 9 (tanh(9) rounds to 1), the sign restored, NaN passed through. Only +, -, *, / and bit
// operations, lane by lane.
inline V8 TanhV8(V8 x) {
  const I8 sign = SplatI(static_cast<int32_t>(0x80000000u));
  const I8 xi = AsI(x);
  V8 a = AsF(xi & ~sign);
  a = Select(a < Splat(9.0f), a, Splat(9.0f));
  const V8 y = a + a;
  const V8 round = Splat(12582912.0f);  // 1.5 * 2^23: adding it rounds to an integer
  const V8 kf = (y * Splat(1.44269504088896341f) + round) - round;
  const V8 r = (y - kf * Splat(0.693145751953125f)) - kf * Splat(1.42860682030941723212e-6f);
  const V8 one = Splat(1.0f);
  const V8 p = r * (one + r * (Splat(0.5f) +
                               r * (Splat(1.0f / 6) +
                                    r * (Splat(1.0f / 24) +
                                         r * (Splat(1.0f / 120) +
                                              r * (Splat(1.0f / 720) + r * Splat(1.0f / 5040)))))));
  const I8 k = __builtin_convertvector(kf, I8);
  const V8 s = AsF((k + SplatI(127)) << 23);
  const V8 e = s * p + (s - one);
  const V8 t = e / (e + Splat(2.0f));  // >= 0: the sign bit is free for x's
  const V8 signed_t = AsF(AsI(t) | (xi & sign));
  return Select(x != x, x, signed_t);
}

// y[i] = tanh(y[i]), i < n (n a multiple of 8).
__attribute__((target_clones("avx2", "default"))) void TanhArray(float* y, size_t n) {
  for (size_t i = 0; i < n; i += 8) Store(y + i, TanhV8(Load(y + i)));
}

// Y[m][j] = init[m] + sum_k A(m, k) X[k][j] for j < n (n a multiple of kLane), A(m, k) =
// a[m * am + k * ak], k summed in order. Vectorised over j (independent samples), four rows
// of Y and sixteen samples in registers.
__attribute__((target_clones("avx2", "default"))) void MatX(const float* a, int am, int ak,
                                                            const float* init, int rows, int K,
                                                            const float* x, int ldx, float* y,
                                                            int ldy, int n) {
  int m = 0;
  for (; m + 4 <= rows; m += 4) {
    const float* a0 = a + static_cast<size_t>(m) * am;
    for (int j0 = 0; j0 < n; j0 += kLane) {
      V8 acc[4][2];
      for (int r = 0; r < 4; ++r)
        acc[r][0] = acc[r][1] = Splat(init != nullptr ? init[m + r] : 0.0f);
      for (int k = 0; k < K; ++k) {
        const float* xr = x + static_cast<size_t>(k) * ldx + j0;
        const V8 x0 = Load(xr), x1 = Load(xr + 8);
        const float* ak0 = a0 + static_cast<size_t>(k) * ak;
        for (int r = 0; r < 4; ++r) {
          const V8 c = Splat(ak0[static_cast<size_t>(r) * am]);
          acc[r][0] += c * x0;
          acc[r][1] += c * x1;
        }
      }
      for (int r = 0; r < 4; ++r) {
        float* yr = y + static_cast<size_t>(m + r) * ldy + j0;
        Store(yr, acc[r][0]);
        Store(yr + 8, acc[r][1]);
      }
    }
  }
  for (; m < rows; ++m) {
    const float* a0 = a + static_cast<size_t>(m) * am;
    for (int j0 = 0; j0 < n; j0 += kLane) {
      V8 acc0 = Splat(init != nullptr ? init[m] : 0.0f), acc1 = acc0;
      for (int k = 0; k < K; ++k) {
        const float* xr = x + static_cast<size_t>(k) * ldx + j0;
        const V8 c = Splat(a0[static_cast<size_t>(k) * ak]);
        acc0 += c * Load(xr);
        acc1 += c * Load(xr + 8);
      }
      float* yr = y + static_cast<size_t>(m) * ldy + j0;
      Store(yr, acc0);
      Store(yr + 8, acc1);
    }
  }
}

// G[m][k] += sum_{i < n} D[m][i] XT[i][k] (i summed in order from G's value), for k < K.
// Vectorised over k (independent input features), 32 of them in registers; also gb[m] +=
// sum_i D[m][i] in order.
__attribute__((target_clones("avx2", "default"))) void GradW(const float* d, int ldd, int rows,
                                                             const float* xt, int K, int n,
                                                             float* g, float* gb) {
  for (int m = 0; m < rows; ++m) {
    const float* dr = d + static_cast<size_t>(m) * ldd;
    float* gr = g + static_cast<size_t>(m) * K;
    int k0 = 0;
    for (; k0 + 32 <= K; k0 += 32) {
      V8 acc[4];
      for (int h = 0; h < 4; ++h) acc[h] = Load(gr + k0 + 8 * h);
      for (int i = 0; i < n; ++i) {
        const V8 c = Splat(dr[i]);
        const float* xr = xt + static_cast<size_t>(i) * K + k0;
        for (int h = 0; h < 4; ++h) acc[h] += c * Load(xr + 8 * h);
      }
      for (int h = 0; h < 4; ++h) Store(gr + k0 + 8 * h, acc[h]);
    }
    for (; k0 + 8 <= K; k0 += 8) {
      V8 acc = Load(gr + k0);
      for (int i = 0; i < n; ++i) acc += Splat(dr[i]) * Load(xt + static_cast<size_t>(i) * K + k0);
      Store(gr + k0, acc);
    }
    for (; k0 < K; ++k0) {
      float acc = gr[k0];
      for (int i = 0; i < n; ++i) acc += dr[i] * xt[static_cast<size_t>(i) * K + k0];
      gr[k0] = acc;
    }
    float s = gb[m];
    for (int i = 0; i < n; ++i) s += dr[i];
    gb[m] = s;
  }
}

// dpre = g * (1 - y^2) (tanh) or g where y > 0 (relu), in place on g.
__attribute__((target_clones("avx2", "default"))) void ActBackward(bool tanh, const float* y,
                                                                   float* g, size_t n) {
  if (tanh) {
    for (size_t i = 0; i < n; ++i) g[i] = g[i] * (1.0f - y[i] * y[i]);
  } else {
    for (size_t i = 0; i < n; ++i) g[i] = y[i] > 0.0f ? g[i] : 0.0f;
  }
}

// [rows, cols] (leading dimension ld) -> [cols, rows] for the first `cols` columns.
void Transpose(const float* x, int rows, int ld, int cols, float* out) {
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      out[static_cast<size_t>(c) * rows + r] = x[static_cast<size_t>(r) * ld + c];
}

}  // namespace

float FlatTanh(float x) {
  float v[8] = {x, x, x, x, x, x, x, x};
  TanhArray(v, 8);  // the learner's own code path
  return v[0];
}

double FlatLogD(double x) {
  constexpr double kLn2Hi = 6.93147180369123816490e-01;  // fdlibm's split of ln 2
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kSqrtHalf = 0.70710678118654752440;
  int e = 0;
  double m = std::frexp(x, &e);  // exact
  if (m < kSqrtHalf) {
    m *= 2.0;
    --e;
  }
  const double s = (m - 1.0) / (m + 1.0), s2 = s * s;  // |s| <= 0.1716
  double p = 1.0 / 23;
  for (int j = 21; j >= 1; j -= 2) p = 1.0 / j + s2 * p;
  return e * kLn2Hi + (e * kLn2Lo + 2.0 * s * p);
}

double FlatExpD(double y) {
  constexpr double kInvLn2 = 1.44269504088896338700;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr double kRound = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer
  y = y < -700.0 ? -700.0 : (y > 700.0 ? 700.0 : y);
  const double k = (y * kInvLn2 + kRound) - kRound;
  const double r = (y - k * kLn2Hi) - k * kLn2Lo;
  double p = 1.0;
  for (int j = 13; j >= 1; --j) p = 1.0 + r * p / j;
  return std::ldexp(p, static_cast<int>(k));
}

float FlatLogOneMinusTanhSq(float u) {
  constexpr double kLog2 = 0.69314718055994530942;
  const double x = -2.0 * static_cast<double>(u);
  double sp;  // softplus(x) = log(1 + e^x); x itself above torch's threshold 20
  if (x > 20.0) {
    sp = x;
  } else {
    const double t = FlatExpD(x);
    sp = t < 1e-5 ? t * (1.0 - t * (0.5 - t / 3.0)) : FlatLogD(1.0 + t);
  }
  return static_cast<float>(2.0 * (kLog2 - static_cast<double>(u) - sp));
}

void FlatNormalNoise(at::Generator& gen, int n, float* out) {
  auto* g = at::check_generator<at::CPUGeneratorImpl>(gen);
  std::lock_guard<std::mutex> lock(gen.mutex());
  auto uniform = [g] { return static_cast<double>(g->random64() >> 11) * 0x1p-53; };
  int i = 0;
  while (i < n) {
    double x, y, s;
    do {
      x = 2.0 * uniform() - 1.0;
      y = 2.0 * uniform() - 1.0;
      s = x * x + y * y;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * FlatLogD(s) / s);  // sqrt: exact IEEE
    out[i++] = static_cast<float>(x * f);
    if (i < n) out[i++] = static_cast<float>(y * f);
  }
}

void FlatUpdateObsStats(RunningMeanStdImpl* rms, const float* raw, int n) {
  if (n <= 0) return;
  const int d = static_cast<int>(rms->mean.size(0));
  double* mean = rms->mean.data_ptr<double>();
  double* var = rms->var.data_ptr<double>();
  double* count = rms->count.data_ptr<double>();
  const double b = static_cast<double>(n), c = *count, tot = c + b;
  for (int k = 0; k < d; ++k) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) s += raw[static_cast<size_t>(i) * d + k];
    const double bm = s / b;
    double ss = 0.0;
    for (int i = 0; i < n; ++i) {
      const double e = raw[static_cast<size_t>(i) * d + k] - bm;
      ss += e * e;
    }
    const double bv = ss / b;
    const double delta = bm - mean[k];
    const double m2 = (var[k] * c + bv * b) + (delta * delta) * (c * b / tot);
    mean[k] += delta * (b / tot);
    var[k] = m2 / tot;
  }
  *count = tot;
}

void FlatNormalizeObs(const RunningMeanStdImpl& rms, double clip, const float* raw, int n,
                      float* out) {
  const int d = static_cast<int>(rms.mean.size(0));
  const double* mean = rms.mean.data_ptr<double>();
  const double* var = rms.var.data_ptr<double>();
  const float c = static_cast<float>(clip);
  for (int k = 0; k < d; ++k) {
    const float m = static_cast<float>(mean[k]);
    const float sd = static_cast<float>(std::sqrt(var[k] + RunningMeanStdImpl::kVarEps));
    for (int i = 0; i < n; ++i) {
      const size_t j = static_cast<size_t>(i) * d + k;
      const float z = (raw[j] - m) / sd;
      out[j] = z < -c ? -c : (z > c ? c : z);
    }
  }
}

std::string FlatPpoLearner::Unsupported(const ActorCriticImpl& policy, const TrainOptions& o,
                                        int world) {
  if (o.algorithm != "ppo") return "train.algorithm = \"" + o.algorithm + "\" (PPO only)";
  if (world != 1) return "a distributed run (one process only)";
  const PolicyOptions& p = policy.options();
  if (p.hidden_sizes.empty()) return "agent.hidden_sizes = [] (at least one hidden layer)";
  if (p.activation != "tanh" && p.activation != "relu")
    return "agent.activation = \"" + p.activation + "\"";
  return "";
}

FlatPpoLearner::FlatPpoLearner(ActorCritic policy, torch::optim::Adam* optimizer,
                               const TrainOptions& options)
    : policy_(std::move(policy)),
      optimizer_(optimizer),
      options_(options),
      tanh_(policy_->options().activation == "tanh"),
      obs_dim_(policy_->obs_dim()) {
  if (options_.threads > 1) arena_ = std::make_unique<tbb::task_arena>(2);
  params_ = policy_->parameters();
  size_t off = 0;
  for (const auto& p : params_) {
    offset_.push_back(off);
    off += static_cast<size_t>(p.numel());
  }
  grad_.assign(off, 0.0f);
  Bind();
}

// The parameters' storage may change between updates (a checkpoint load set_()s it): the
// pointers are taken again at every update.
void FlatPpoLearner::Bind() {
  for (const auto& p : params_)
    if (!p.is_contiguous() || p.scalar_type() != torch::kFloat32)
      throw std::logic_error("FlatPpoLearner: parameters must be contiguous float32");
  auto find = [this](const torch::Tensor& t) -> size_t {
    for (size_t k = 0; k < params_.size(); ++k)
      if (params_[k].unsafeGetTensorImpl() == t.unsafeGetTensorImpl()) return offset_[k];
    throw std::logic_error("FlatPpoLearner: a tensor that is not a parameter");
  };
  auto dense = [&](const torch::nn::Linear& l) {
    Dense d{};
    d.w = l->weight.data_ptr<float>();
    d.b = l->bias.data_ptr<float>();
    d.out = static_cast<int>(l->weight.size(0));
    d.in = static_cast<int>(l->weight.size(1));
    d.gw = find(l->weight);
    d.gb = find(l->bias);
    return d;
  };
  actor_.layers.clear();
  critic_.layers.clear();
  for (const auto& l : policy_->actor_layers()) actor_.layers.push_back(dense(l));
  for (const auto& l : policy_->critic_layers()) critic_.layers.push_back(dense(l));
  mean_head_ = dense(policy_->mean_head());
  value_head_ = dense(policy_->value_head());
  log_std_ = policy_->log_std().data_ptr<float>();
  g_log_std_ = find(policy_->log_std());
}

template <typename F, typename G>
void FlatPpoLearner::Both(const F& f, const G& g) {
  if (arena_ == nullptr) {
    f();
    g();
    return;
  }
  arena_->execute([&] { tbb::parallel_invoke(f, g); });
}

void FlatPpoLearner::Forward(Trunk* t, const float* x0, int n) {
  const float* in = x0;
  for (size_t l = 0; l < t->layers.size(); ++l) {
    const Dense& d = t->layers[l];
    float* out = t->act[l].data();
    MatX(d.w, d.in, 1, d.b, d.out, d.in, in, np_, out, np_, np_);
    if (tanh_) {
      TanhArray(out, static_cast<size_t>(d.out) * np_);
    } else {
      for (size_t i = 0; i < static_cast<size_t>(d.out) * np_; ++i)
        out[i] = out[i] > 0.0f ? out[i] : 0.0f;
    }
    // The next layer's (or the head's) input, sample-major, for the weight gradients.
    Transpose(out, d.out, np_, n, t->in_t[l + 1].data());
    in = out;
  }
}

void FlatPpoLearner::Backward(Trunk* t, const float* x0_t, int n) {
  for (size_t l = t->layers.size(); l-- > 0;) {
    const Dense& d = t->layers[l];
    float* g = t->grad[l].data();
    ActBackward(tanh_, t->act[l].data(), g, static_cast<size_t>(d.out) * np_);
    const float* in_t = l == 0 ? x0_t : t->in_t[l].data();
    GradW(g, np_, d.out, in_t, d.in, n, grad_.data() + d.gw, grad_.data() + d.gb);
    if (l > 0) {
      // d(input)[k][j] = sum_o W[o][k] g[o][j]: A(k, o) = w[o * in + k].
      MatX(d.w, 1, d.in, nullptr, d.in, d.out, g, np_, t->grad[l - 1].data(), np_, np_);
    }
  }
}

bool FlatPpoLearner::Step(double lr, UpdateStats* stats) {
  // clip_grad_norm_: the global 2-norm (here one sequential double sum), coefficient
  // min(1, max_norm / (norm + 1e-6)) applied to every gradient.
  double sq = 0.0;
  for (float g : grad_) sq += static_cast<double>(g) * g;
  const float norm = static_cast<float>(std::sqrt(sq));
  stats->grad_norm = norm;
  if (!std::isfinite(norm)) {
    stats->finite = false;
    return false;
  }
  const float max_norm = options_.max_grad_norm > 0.0 ? static_cast<float>(options_.max_grad_norm)
                                                      : std::numeric_limits<float>::infinity();
  const float coef = std::min(max_norm / (norm + 1e-6f), 1.0f);
  for (float& g : grad_) g *= coef;
  for (auto& group : optimizer_->param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
  const auto& ao =
      static_cast<const torch::optim::AdamOptions&>(optimizer_->param_groups().front().options());
  const double b1 = std::get<0>(ao.betas()), b2 = std::get<1>(ao.betas());
  const float b1f = static_cast<float>(b1), b2f = static_cast<float>(b2);
  const float a1 = static_cast<float>(1.0 - b1), a2 = static_cast<float>(1.0 - b2);
  const float eps = static_cast<float>(ao.eps());
  auto& states = optimizer_->state();
  for (size_t k = 0; k < params_.size(); ++k) {
    const torch::Tensor& p = params_[k];
    auto& slot = states[c10::guts::to_string(p.unsafeGetTensorImpl())];
    if (!slot) {  // as Adam::step's lazy initialisation
      auto s = std::make_unique<torch::optim::AdamParamState>();
      s->step(0);
      s->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
      s->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
      slot = std::move(s);
    }
    auto& st = static_cast<torch::optim::AdamParamState&>(*slot);
    st.step(st.step() + 1);
    const double bc1 = 1.0 - PowInt(b1, st.step());
    const double bc2 = 1.0 - PowInt(b2, st.step());
    const float step_size = static_cast<float>(-lr / bc1);
    const float bc2_sqrt = static_cast<float>(std::sqrt(bc2));
    float* w = p.data_ptr<float>();
    float* m = st.exp_avg().data_ptr<float>();
    float* v = st.exp_avg_sq().data_ptr<float>();
    const float* g = grad_.data() + offset_[k];
    const int64_t n = p.numel();
    for (int64_t i = 0; i < n; ++i) {
      m[i] = m[i] * b1f + a1 * g[i];
      v[i] = v[i] * b2f + a2 * g[i] * g[i];
      const float denom = std::sqrt(v[i]) / bc2_sqrt + eps;
      w[i] = w[i] + step_size * m[i] / denom;
    }
  }
  ++stats->gradient_steps;
  return true;
}

void FlatPpoLearner::Reserve(int mb) {
  const int np = (mb + kLane - 1) / kLane * kLane;
  if (np != np_) {
    np_ = np;
    const int d = obs_dim_;
    x0_.assign(static_cast<size_t>(d) * np, 0.0f);
    x0_t_.assign(static_cast<size_t>(np) * d, 0.0f);
    for (Trunk* t : {&actor_, &critic_}) {
      t->act.clear();
      t->in_t.assign(1, {});
      t->grad.clear();
      for (const Dense& l : t->layers) {
        t->act.emplace_back(static_cast<size_t>(l.out) * np, 0.0f);
        t->in_t.emplace_back(static_cast<size_t>(np) * l.out, 0.0f);
        t->grad.emplace_back(static_cast<size_t>(l.out) * np, 0.0f);
      }
    }
    mu_.assign(np, 0.0f);
    v_.assign(np, 0.0f);
    dmu_.assign(np, 0.0f);
    dv_.assign(np, 0.0f);
  }
}

void FlatPpoLearner::Predict(const float* obs_n, int n, float* mu, float* value) {
  Bind();
  Reserve(n);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < obs_dim_; ++k)
      x0_[static_cast<size_t>(k) * np_ + i] = obs_n[static_cast<size_t>(i) * obs_dim_ + k];
  Forward(&actor_, x0_.data(), n);
  MatX(mean_head_.w, mean_head_.in, 1, mean_head_.b, 1, mean_head_.in, actor_.act.back().data(),
       np_, mu_.data(), np_, np_);
  Trunk* ct = critic_.layers.empty() ? &actor_ : &critic_;
  if (ct != &actor_) Forward(&critic_, x0_.data(), n);
  MatX(value_head_.w, value_head_.in, 1, value_head_.b, 1, value_head_.in, ct->act.back().data(),
       np_, v_.data(), np_, np_);
  if (mu != mu_.data()) std::memcpy(mu, mu_.data(), sizeof(float) * n);
  if (value != v_.data()) std::memcpy(value, v_.data(), sizeof(float) * n);
}

float FlatPpoLearner::LogHalfRange() const {
  return static_cast<float>(FlatLogD(0.5 * (policy_->action_high() - policy_->action_low())));
}

void FlatPpoLearner::Act(const float* obs_n, const float* noise, int n, float* u, float* action,
                         float* logp, float* value) {
  Bind();
  Reserve(n);  // before taking mu_'s address (Predict's Reserve is then a no-op)
  Predict(obs_n, n, mu_.data(), value);
  const float log_std = *log_std_;
  const float sigma = FlatExp(log_std), sigma_inv = FlatExp(-log_std);
  const float log_half = LogHalfRange();
  for (int i = 0; i < n; ++i) {
    u[i] = mu_[i] + sigma * noise[i];
    const float z = (u[i] - mu_[i]) * sigma_inv;
    const float gauss = -0.5f * (z * z) - log_std - kHalfLog2PiF;
    logp[i] = (gauss - log_half) - FlatLogOneMinusTanhSq(u[i]);
  }
  Squash(u, n, action);
}

void FlatPpoLearner::DeterministicAction(const float* obs_n, int n, float* action) {
  Bind();
  Reserve(n);
  Predict(obs_n, n, mu_.data(), v_.data());
  Squash(mu_.data(), n, action);
}

void FlatPpoLearner::Squash(const float* u, int n, float* action) {
  const double lo = policy_->action_low(), hi = policy_->action_high();
  const float half = static_cast<float>(0.5 * (hi - lo)), lof = static_cast<float>(lo),
              hif = static_cast<float>(hi);
  for (int i = 0; i < n; ++i) {
    const float a = lof + half * (FlatTanh(u[i]) + 1.0f);
    action[i] = a < lof ? lof : (a > hif ? hif : a);
  }
}

UpdateStats FlatPpoLearner::Update(const RolloutBuffer& buffer, double learning_rate,
                                   at::Generator& gen) {
  using Clock = std::chrono::steady_clock;
  UpdateStats stats;
  Bind();
  const int64_t n = buffer.size();
  if (n % options_.minibatches != 0)
    throw std::logic_error("PPO: minibatches does not divide the batch");
  const int mb = static_cast<int>(n / options_.minibatches);
  Reserve(mb);
  const float* obs = buffer.obs().data();
  const float* raw = buffer.raw_actions().data();
  const float* old_logp = buffer.logp().data();
  const float* old_values = buffer.values().data();
  const float* returns = buffer.returns().data();
  const float* advantages = buffer.advantages().data();
  // log(1 - tanh^2 u) of every stored action, once per update, as the LibTorch path computes it.
  lcorr_.resize(static_cast<size_t>(n));
  for (int64_t s = 0; s < n; ++s) lcorr_[s] = FlatLogOneMinusTanhSq(raw[s]);
  const float* lcorr = lcorr_.data();
  const float log_half = LogHalfRange();
  const float eps = static_cast<float>(options_.clip_range);
  const float lo = 1.0f - eps, hi = 1.0f + eps;
  const float ent_coef = static_cast<float>(options_.ent_coef);
  const float vf_coef = static_cast<float>(options_.vf_coef);
  const float vclip = static_cast<float>(options_.clip_range_vf);
  const bool shared = critic_.layers.empty();
  const float inv_mb = 1.0f / static_cast<float>(mb);
  UpdateSums sums;
  std::vector<float> adv(static_cast<size_t>(n));
  for (int epoch = 0; epoch < options_.ppo_epochs; ++epoch) {
    const torch::Tensor perm = torch::randperm(n, gen, torch::kLong);
    const int64_t* order = perm.data_ptr<int64_t>();
    // Per-minibatch advantage normalization, (A - mean) / (std + 1e-8), unbiased std (double
    // sums in sample order, rounded to float as the LibTorch path's statistics are).
    for (int m = 0; m < options_.minibatches; ++m) {
      float* a = adv.data() + static_cast<size_t>(m) * mb;
      const int64_t* idx = order + static_cast<int64_t>(m) * mb;
      for (int i = 0; i < mb; ++i) a[i] = advantages[idx[i]];
      if (!options_.normalize_advantages || mb < 2) continue;
      double s = 0.0;
      for (int i = 0; i < mb; ++i) s += a[i];
      const double mean = s / mb;
      double ss = 0.0;
      for (int i = 0; i < mb; ++i) ss += (a[i] - mean) * (a[i] - mean);
      const float meanf = static_cast<float>(mean);
      const float stdf = static_cast<float>(std::sqrt(ss / (mb - 1)));
      for (int i = 0; i < mb; ++i) a[i] = (a[i] - meanf) / (stdf + 1e-8f);
    }
    double epoch_kl = 0;
    int64_t epoch_count = 0;
    for (int m = 0; m < options_.minibatches; ++m) {
      const int64_t* idx = order + static_cast<int64_t>(m) * mb;
      const float* a = adv.data() + static_cast<size_t>(m) * mb;
      // Gather: feature-major x0 [d, np] (zero padding), sample-major x0_t [mb, d].
      for (int i = 0; i < mb; ++i) {
        const float* row = obs + idx[i] * obs_dim_;
        std::memcpy(x0_t_.data() + static_cast<size_t>(i) * obs_dim_, row,
                    sizeof(float) * obs_dim_);
        for (int k = 0; k < obs_dim_; ++k) x0_[static_cast<size_t>(k) * np_ + i] = row[k];
      }
      // The actor's and the critic's forwards are independent: two tasks when train.threads
      // > 1, the same operations (and bits) either way.
      Trunk* ct = shared ? &actor_ : &critic_;
      auto actor_forward = [&] {
        Forward(&actor_, x0_.data(), mb);
        MatX(mean_head_.w, mean_head_.in, 1, mean_head_.b, 1, mean_head_.in,
             actor_.act.back().data(), np_, mu_.data(), np_, np_);
      };
      auto critic_forward = [&] {
        if (!shared) Forward(&critic_, x0_.data(), mb);
        MatX(value_head_.w, value_head_.in, 1, value_head_.b, 1, value_head_.in,
             ct->act.back().data(), np_, v_.data(), np_, np_);
      };
      if (shared) {
        actor_forward();
        critic_forward();
      } else {
        Both(actor_forward, critic_forward);
      }
      // The loss and its gradient w.r.t. mu, V and log sigma, sample by sample.
      const float log_std = *log_std_;
      const float sigma_inv = FlatExp(-log_std);
      double pl = 0, vl = 0, kl = 0, cf = 0, dlog_std = 0;
      for (int i = 0; i < mb; ++i) {
        const int64_t s = idx[i];
        const float z = (raw[s] - mu_[i]) * sigma_inv;
        const float gauss = -0.5f * (z * z) - log_std - kHalfLog2PiF;
        const float logp = (gauss - log_half) - lcorr[s];
        const float log_ratio = logp - old_logp[s];
        const float ratio = FlatExp(log_ratio);
        const float rc = ratio < lo ? lo : (ratio > hi ? hi : ratio);
        const float pa = -a[i] * ratio, pb = -a[i] * rc;
        const bool inside = ratio >= lo && ratio <= hi;
        // d max(pa, pb) / d ratio (torch: half to each side at a tie; clamp inside only).
        float dr;
        if (pa > pb) {
          dr = -a[i];
        } else if (pa < pb) {
          dr = inside ? -a[i] : 0.0f;
        } else {
          dr = 0.5f * -a[i] + (inside ? 0.5f * -a[i] : 0.0f);
        }
        pl += pa > pb ? pa : pb;
        const float dlogp = dr * inv_mb * ratio;
        dmu_[i] = dlogp * z * sigma_inv;
        dlog_std += dlogp * (z * z - 1.0f);
        kl += (ratio - 1.0f) - log_ratio;
        cf += std::fabs(ratio - 1.0f) > eps ? 1.0 : 0.0;
        // Value loss 0.5 c_V mean(...): d/dV.
        const float e1 = v_[i] - returns[s];
        float dvl;
        if (vclip > 0.0f) {
          const float dv = v_[i] - old_values[s];
          const float dvc = dv < -vclip ? -vclip : (dv > vclip ? vclip : dv);
          const float e2 = (old_values[s] + dvc) - returns[s];
          const float q1 = e1 * e1, q2 = e2 * e2;
          const bool in_c = dv >= -vclip && dv <= vclip;
          if (q1 > q2) {
            dvl = 2.0f * e1;
          } else if (q1 < q2) {
            dvl = in_c ? 2.0f * e2 : 0.0f;
          } else {
            dvl = e1 + (in_c ? e2 : 0.0f);
          }
          vl += q1 > q2 ? q1 : q2;
        } else {
          dvl = 2.0f * e1;
          vl += e1 * e1;
        }
        dv_[i] = vf_coef * 0.5f * inv_mb * dvl;
      }
      for (int i = mb; i < np_; ++i) dmu_[i] = dv_[i] = 0.0f;
      const double pg = pl / mb, value_loss = 0.5 * vl / mb;
      const double entropy = 0.5 + 0.91893853320467274178 + log_std;
      const double loss = pg - options_.ent_coef * entropy + options_.vf_coef * value_loss;
      sums.Add(pg, value_loss, entropy, kl / mb, cf / mb);
      epoch_kl += kl / mb;
      ++epoch_count;
      const auto t_backward = Clock::now();
      bool ok = std::isfinite(loss);
      if (ok) {
        std::fill(grad_.begin(), grad_.end(), 0.0f);
        // A scheduled log std is the trainer's (LogStdAt), not the loss's: no gradient.
        grad_[g_log_std_] =
            options_.log_std_schedule == "learned" ? static_cast<float>(dlog_std) - ent_coef : 0.0f;
        // Heads: their weight gradients, then the gradient w.r.t. the trunks' outputs (a
        // shared trunk gets both heads' contributions, the mean head's first).
        auto head = [&](const Dense& h, const float* dy, Trunk* t, bool add) {
          GradW(dy, np_, 1, t->in_t.back().data(), h.in, mb, grad_.data() + h.gw,
                grad_.data() + h.gb);
          float* g = t->grad.back().data();
          for (int k = 0; k < h.in; ++k) {
            float* row = g + static_cast<size_t>(k) * np_;
            if (add) {
              for (int j = 0; j < np_; ++j) row[j] = row[j] + h.w[k] * dy[j];
            } else {
              for (int j = 0; j < np_; ++j) row[j] = h.w[k] * dy[j];
            }
          }
        };
        if (shared) {
          head(mean_head_, dmu_.data(), &actor_, false);
          head(value_head_, dv_.data(), &actor_, true);
          Backward(&actor_, x0_t_.data(), mb);
        } else {
          Both(
              [&] {
                head(mean_head_, dmu_.data(), &actor_, false);
                Backward(&actor_, x0_t_.data(), mb);
              },
              [&] {
                head(value_head_, dv_.data(), &critic_, false);
                Backward(&critic_, x0_t_.data(), mb);
              });
        }
      } else {
        stats.finite = false;
      }
      const auto t_optimizer = Clock::now();
      stats.backward_s += std::chrono::duration<double>(t_optimizer - t_backward).count();
      if (ok) ok = Step(learning_rate, &stats);
      stats.optimizer_s += std::chrono::duration<double>(Clock::now() - t_optimizer).count();
      if (!ok) {
        sums.WriteLosses(&stats);
        return stats;
      }
    }
    if (options_.target_kl > 0.0 && epoch_kl / epoch_count > options_.target_kl) break;
  }
  sums.Write(&stats);
  return stats;
}

}  // namespace vsl::agents
