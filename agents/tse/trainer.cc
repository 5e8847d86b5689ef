#include "agents/tse/trainer.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>

#include "agents/archive.h"
#include "agents/run_dir.h"
#include "agents/tse/checkpoint.h"
#include "agents/tse/model.h"
#include "src/tse/evaluation.h"
#include "src/tse/predictor.h"
#include "src/util/input_error.h"
#include "src/util/random.h"

namespace vsl::agents {
namespace {

constexpr const char* kMetricsHeader = "epoch,steps,train_loss,lr,samples_per_s,wall_s\n";
constexpr const char* kEvalHeader =
    "epoch,steps,val_loss,precision,recall,f1,speed_mae_mps,persistence_f1\n";

// A dataset split as tensors: speed [N, H, S], tod [N], labels [N, S].
struct Split {
  torch::Tensor speed, tod, labels;
  tse::TseDataset data;
  int64_t size() const { return speed.defined() ? speed.size(0) : 0; }
};

Split MakeSplit(tse::TseDataset d) {
  Split s;
  const int64_t n = static_cast<int64_t>(d.samples()), h = d.history_steps,
                g = static_cast<int64_t>(d.segments());
  s.speed = torch::from_blob(d.speed_mps.data(), {n, h, g}, torch::kFloat32).clone();
  s.tod = torch::from_blob(d.time_of_day_s.data(), {n}, torch::kFloat64).to(torch::kFloat32);
  s.labels = torch::from_blob(d.frontier.data(), {n, g}, torch::kUInt8).to(torch::kFloat32);
  s.data = std::move(d);
  return s;
}

}  // namespace

struct TseTrainer::Impl {
  TseTrainSetup setup;
  TseContract contract;
  Split train, val;
  FrontierTransformer model{nullptr};
  std::unique_ptr<torch::optim::Adam> opt;
  at::Generator gen;
  TseCheckpointState state;
  std::function<void(int64_t)> callback;
  std::string last_checkpoint;
  double persistence_f1 = 0.0;

  RunDirectory run{"", "", true};
  int64_t StepsPerEpoch() const {
    return (train.size() + setup.train.batch_size - 1) / setup.train.batch_size;
  }
  std::string Snapshot() {
    state.shuffle_rng_state = gen.get_state();
    state.default_rng_state = DefaultRngState();
    state.config_text = setup.config_text;
    return SerializeTseCheckpoint(setup.model, contract, *model, opt.get(), state);
  }
  struct EvalRow {
    double loss = 0, precision = 0, recall = 0, f1 = 0, mae = 0;
  };
  EvalRow Evaluate();
};

TseTrainer::Impl::EvalRow TseTrainer::Impl::Evaluate() {
  torch::NoGradGuard ng;
  model->eval();
  const int64_t n = val.size(), g = static_cast<int64_t>(val.data.segments());
  const int64_t h = val.data.history_steps;
  tse::FrontierScore score;
  double loss_sum = 0.0, abs_sum = 0.0;
  const design::FrontierOptions fo = val.data.frontier_options();
  const double* x = val.data.segment_position_m.data();
  std::vector<uint8_t> flags(static_cast<size_t>(g));
  std::vector<double> newest(static_cast<size_t>(g)), filled(static_cast<size_t>(g));
  const torch::Tensor pw = torch::full({1}, setup.train.pos_weight);
  for (int64_t b0 = 0; b0 < n; b0 += 512) {
    const int64_t b1 = std::min(n, b0 + 512);
    const torch::Tensor logits =
        model->forward(val.speed.slice(0, b0, b1), val.tod.slice(0, b0, b1));
    const torch::Tensor lab = val.labels.slice(0, b0, b1);
    loss_sum += torch::binary_cross_entropy_with_logits(logits, lab, {}, pw, at::Reduction::Sum)
                    .item<double>();
    const torch::Tensor prob = torch::sigmoid(logits).contiguous();
    const float* p = prob.data_ptr<float>();
    for (int64_t i = b0; i < b1; ++i) {
      for (int64_t j = 0; j < g; ++j)
        flags[j] = j + 1 < g && p[(i - b0) * g + j] > setup.model.threshold ? 1 : 0;
      score.Add(flags.data(), val.data.frontier.data() + i * g, static_cast<size_t>(g));
      const float* w = val.data.window(static_cast<size_t>(i)) + (h - 1) * g;
      for (int64_t j = 0; j < g; ++j) newest[j] = w[j];
      tse::FillPredictedSpeeds(fo, setup.fill, x, newest.data(), flags.data(),
                               static_cast<size_t>(g), filled.data());
      const float* vt = val.data.target_speed_mps.data() + i * g;
      for (int64_t j = 0; j < g; ++j) abs_sum += std::abs(filled[j] - vt[j]);
    }
  }
  model->train();
  EvalRow r;
  r.loss = loss_sum / static_cast<double>(std::max<int64_t>(1, n * g));
  r.precision = score.precision();
  r.recall = score.recall();
  r.f1 = score.f1();
  r.mae = abs_sum / static_cast<double>(std::max<int64_t>(1, n * g));
  return r;
}

TseTrainer::TseTrainer(const TseTrainSetup& setup, const tse::TseDataset& data)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.setup = setup;
  setup.model.Validate();
  setup.train.Validate();
  setup.fill.Validate();
  data.Validate("tse train dataset");
  std::set<int32_t> days(data.day.begin(), data.day.end());
  if (days.size() < 2)
    throw InputError("tse train: the dataset holds " + std::to_string(days.size()) +
                     " day(s); a train/validation split by day needs at least 2");
  const std::vector<int32_t> ids(days.begin(), days.end());
  const size_t nval = std::clamp<size_t>(
      static_cast<size_t>(std::ceil(setup.train.val_fraction * static_cast<double>(ids.size()))), 1,
      ids.size() - 1);
  const int32_t first_val = ids[ids.size() - nval];
  m.train = MakeSplit(data.Filter([&](int32_t d) { return d < first_val; }));
  m.val = MakeSplit(data.Filter([&](int32_t d) { return d >= first_val; }));
  m.contract.segment_position_m = data.segment_position_m;
  m.contract.history_steps = static_cast<int>(data.history_steps);
  m.contract.step_s = data.step_s;
  m.contract.horizon_s = data.horizon_s;
  m.contract.congested_speed_mps = data.congested_speed_mps;
  m.contract.min_speed_drop_mps = data.min_speed_drop_mps;
  m.contract.fill = setup.fill;

  torch::set_num_threads(setup.train.threads);
  torch::manual_seed(setup.train.seed);
  m.model = FrontierTransformer(setup.model, static_cast<int>(data.segments()),
                                static_cast<int>(data.history_steps));
  // Input normalization from the training split only.
  TseNormalization nz;
  nz.speed_mean_mps = m.train.speed.mean().item<double>();
  nz.speed_std_mps = std::max(1e-3, m.train.speed.std().item<double>());
  nz.tod_mean_s = m.train.tod.mean().item<double>();
  nz.tod_std_s = std::max(1.0, m.train.tod.to(torch::kFloat64).std().item<double>());
  m.model->SetNormalization(nz);
  m.opt = std::make_unique<torch::optim::Adam>(
      m.model->parameters(), torch::optim::AdamOptions(setup.train.learning_rate)
                                 .betas({setup.train.adam_beta1, setup.train.adam_beta2})
                                 .eps(setup.train.adam_eps)
                                 .weight_decay(setup.train.weight_decay));
  m.gen = at::detail::createCPUGenerator(SplitMix64(setup.train.seed));
  // Persistence on the validation days, for the eval.csv reference column.
  const auto base = tse::EvaluatePredictors(m.val.data, nullptr, setup.fill);
  m.persistence_f1 = base[0].all.f1();
}

TseTrainer::~TseTrainer() = default;

void TseTrainer::set_epoch_callback(std::function<void(int64_t)> cb) {
  impl_->callback = std::move(cb);
}

TseTrainOutcome TseTrainer::Run(bool resume) {
  Impl& m = *impl_;
  const TseTrainOptions& o = m.setup.train;
  const std::string& dir = m.setup.run_dir;
  m.run = RunDirectory(dir, "tse.output.run_dir", true);
  if (!resume) {
    m.run.CreateNew(m.setup.config_text, kMetricsHeader, kEvalHeader);
  } else {
    const std::string latest = m.run.LatestForResume();
    TseCheckpointReader r(latest);
    const TseModelOptions& a = r.arch();
    if (a.d_model != m.setup.model.d_model || a.heads != m.setup.model.heads ||
        a.layers != m.setup.model.layers || a.ffn_dim != m.setup.model.ffn_dim ||
        a.neighbor_segments != m.setup.model.neighbor_segments ||
        r.contract().segment_position_m != m.contract.segment_position_m ||
        r.contract().history_steps != m.contract.history_steps)
      throw InputError(latest +
                       ": the network or the dataset layout differs from the config / --data");
    r.LoadModel(*m.model);
    r.LoadOptimizer(*m.opt);
    m.state = r.state();
    if (!m.state.shuffle_rng_state.defined() || !m.state.default_rng_state.defined())
      throw InputError(latest + ": checkpoint lacks the RNG states");
    m.gen.set_state(m.state.shuffle_rng_state);
    SetDefaultRngState(m.state.default_rng_state);
    m.run.PrepareResume(kMetricsHeader, kEvalHeader, m.state.epoch);
    m.last_checkpoint = latest;
  }
  m.run.OpenCsv();
  if (m.setup.progress)
    std::printf(
        "tse train: %lld train / %lld validation windows, %lld steps per epoch, "
        "persistence F1 on validation %.4f\n",
        static_cast<long long>(m.train.size()), static_cast<long long>(m.val.size()),
        static_cast<long long>(m.StepsPerEpoch()), m.persistence_f1);
  const int64_t total_steps = m.StepsPerEpoch() * o.epochs;
  const torch::Tensor pw = torch::full({1}, o.pos_weight);
  TseTrainOutcome out;
  auto finish = [&](bool interrupted, const std::string& msg) {
    out.interrupted = interrupted;
    out.epochs = m.state.epoch;
    out.steps = m.state.step;
    out.best_f1 = m.state.best_f1;
    out.last_checkpoint = m.last_checkpoint;
    out.message = msg;
    m.run.CloseCsv();
    return out;
  };
  m.model->train();
  while (m.state.epoch < o.epochs) {
    if (StopRequested()) {
      m.last_checkpoint = m.run.WriteCheckpoint(m.state.epoch, m.Snapshot(), o.keep_checkpoints);
      return finish(true, "stopped at epoch " + std::to_string(m.state.epoch) + "; checkpoint " +
                              m.last_checkpoint + "; continue with vsl tse train --resume " + dir);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const torch::Tensor perm = torch::randperm(m.train.size(), m.gen, torch::kLong);
    double loss_sum = 0.0;
    int64_t seen = 0;
    double lr = o.learning_rate;
    for (int64_t b0 = 0; b0 < m.train.size(); b0 += o.batch_size) {
      const torch::Tensor idx = perm.slice(0, b0, std::min(m.train.size(), b0 + o.batch_size));
      ++m.state.step;
      lr = TseLearningRate(o, m.state.step, total_steps);
      for (auto& group : m.opt->param_groups())
        static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
      m.opt->zero_grad();
      const torch::Tensor logits =
          m.model->forward(m.train.speed.index_select(0, idx), m.train.tod.index_select(0, idx));
      const torch::Tensor loss = torch::binary_cross_entropy_with_logits(
          logits, m.train.labels.index_select(0, idx), {}, pw, at::Reduction::Mean);
      loss.backward();
      if (o.max_grad_norm > 0.0)
        torch::nn::utils::clip_grad_norm_(m.model->parameters(), o.max_grad_norm);
      m.opt->step();
      const double l = loss.item<double>();
      if (!std::isfinite(l)) {
        out.exit_code = 1;
        return finish(false, "training diverged at step " + std::to_string(m.state.step) +
                                 " (non-finite loss); last checkpoint " +
                                 (m.last_checkpoint.empty() ? "(none)" : m.last_checkpoint));
      }
      loss_sum += l * static_cast<double>(idx.size(0));
      seen += idx.size(0);
    }
    ++m.state.epoch;
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    m.state.wall_s += dt;
    const Impl::EvalRow e = m.Evaluate();
    m.run.AppendMetrics(std::to_string(m.state.epoch) + ',' + std::to_string(m.state.step) + ',' +
                        CsvNumber(loss_sum / std::max<int64_t>(1, seen)) + ',' + CsvNumber(lr) +
                        ',' + CsvNumber(dt > 0 ? seen / dt : 0.0) + ',' +
                        CsvNumber(m.state.wall_s));
    m.run.AppendEval(std::to_string(m.state.epoch) + ',' + std::to_string(m.state.step) + ',' +
                     CsvNumber(e.loss) + ',' + CsvNumber(e.precision) + ',' + CsvNumber(e.recall) +
                     ',' + CsvNumber(e.f1) + ',' + CsvNumber(e.mae) + ',' +
                     CsvNumber(m.persistence_f1));
    const bool best = e.f1 > m.state.best_f1;
    if (best) {
      m.state.best_f1 = e.f1;
      m.state.best_epoch = m.state.epoch;
    }
    const bool last = m.state.epoch == o.epochs;
    const bool periodic =
        o.checkpoint_every_epochs > 0 && m.state.epoch % o.checkpoint_every_epochs == 0;
    if (best || last || periodic) {
      const std::string bytes = m.Snapshot();
      if (periodic || last)
        m.last_checkpoint = m.run.WriteCheckpoint(m.state.epoch, bytes, o.keep_checkpoints);
      if (best) m.run.WriteBest(bytes);
    }
    if (m.setup.progress) {
      std::printf(
          "epoch %lld/%d | loss %.5f | val loss %.5f P %.3f R %.3f F1 %.4f | speed MAE "
          "%.3f m/s | lr %.2e | %.1f s\n",
          static_cast<long long>(m.state.epoch), o.epochs, loss_sum / std::max<int64_t>(1, seen),
          e.loss, e.precision, e.recall, e.f1, e.mae, lr, dt);
      std::fflush(stdout);
    }
    if (m.callback) m.callback(m.state.epoch);
  }
  return finish(false, "training complete: " + std::to_string(m.state.epoch) + " epochs, " +
                           std::to_string(m.state.step) + " steps, best validation F1 " +
                           CsvNumber(m.state.best_f1) + " (epoch " +
                           std::to_string(m.state.best_epoch) + "); checkpoint " +
                           m.last_checkpoint);
}

std::string ResolveTseCheckpoint(const std::string& path) {
  return ResolveCheckpoint(path, "--checkpoint");
}

}  // namespace vsl::agents
