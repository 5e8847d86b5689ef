// The TSE frontier Transformer: shapes, checkpoint round trip, exact resume, export
// (C++ torch::jit::load and /usr/bin/python3 torch), learning a moving frontier.
#include "agents/tse/model.h"

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "agents/trainer.h"
#include "agents/tse/checkpoint.h"
#include "agents/tse/export.h"
#include "agents/tse/trainer.h"
#include "src/tse/dataset.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

constexpr int kSegs = 8, kHist = 3;

TseModelOptions Small() {
  TseModelOptions o;
  o.d_model = 8;
  o.heads = 2;
  o.layers = 1;
  o.ffn_dim = 16;
  o.dropout = 0.1;
  return o;
}

// Days with a jam whose head moves one segment upstream per step from a day-dependent
// start: the label (3 steps ahead) is 3 segments upstream of the newest head.
tse::TseDataset MovingDays(int days) {
  tse::TseDataset ds;
  for (int j = 0; j < kSegs; ++j) ds.segment_position_m.push_back(200.0 + 400.0 * j);
  ds.history_steps = kHist;
  ds.step_s = 60.0;
  ds.horizon_s = 180.0;
  ds.congested_speed_mps = 17.88;
  ds.min_speed_drop_mps = 8.94;
  for (int d = 0; d < days; ++d) {
    tse::DaySeries day;
    day.day = d;
    day.time_of_day0_s = 25000.0 + 60.0 * d;
    for (int k = 0; k < 12; ++k) {
      const int head = 7 - (k + d) % 8;
      for (int j = 0; j < kSegs; ++j) day.speed_mps.push_back(j <= head && head < 7 ? 6.0 : 28.0);
    }
    tse::AppendDaySamples(day, &ds);
  }
  return ds;
}

std::string TempDir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("vsl_tse_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

TEST(FrontierTransformer, ShapesAndFeatures) {
  torch::manual_seed(1);
  FrontierTransformer m(Small(), kSegs, kHist);
  const torch::Tensor speed = torch::rand({5, kHist, kSegs}) * 30.0;
  const torch::Tensor tod = torch::full({5}, 27000.0);
  EXPECT_EQ(m->Features(speed, tod).sizes(), torch::IntArrayRef({5, kSegs, 3 * kHist + 1}));
  EXPECT_EQ(m->forward(speed, tod).sizes(), torch::IntArrayRef({5, kSegs}));
  TseModelOptions bad = Small();
  bad.heads = 3;
  EXPECT_THROW(FrontierTransformer(bad, kSegs, kHist), InputError);
}

TEST(FrontierTransformer, CheckpointRoundTrip) {
  torch::manual_seed(2);
  FrontierTransformer m(Small(), kSegs, kHist);
  TseNormalization nz{18.0, 9.0, 26000.0, 1200.0};
  m->SetNormalization(nz);
  m->eval();
  TseContract c;
  for (int j = 0; j < kSegs; ++j) c.segment_position_m.push_back(200.0 + 400.0 * j);
  c.history_steps = kHist;
  c.congested_speed_mps = 17.88;
  c.min_speed_drop_mps = 8.94;
  TseCheckpointState st;
  st.epoch = 4;
  st.config_text = "[tse.model]\n";
  const std::string path = (fs::temp_directory_path() / "vsl_tse_ckpt_rt.pt").string();
  {
    std::ofstream f(path, std::ios::binary);
    f << SerializeTseCheckpoint(Small(), c, *m, nullptr, st);
  }
  TseCheckpointReader r(path);
  EXPECT_EQ(r.state().epoch, 4);
  EXPECT_EQ(r.contract().segment_position_m, c.segment_position_m);
  FrontierTransformer back = r.MakeModel();
  back->eval();
  EXPECT_NEAR(back->normalization().tod_std_s, 1200.0, 1e-3);
  const torch::Tensor speed = torch::rand({4, kHist, kSegs}) * 30.0;
  const torch::Tensor tod = torch::full({4}, 26500.0);
  torch::NoGradGuard ng;
  EXPECT_TRUE(torch::equal(m->forward(speed, tod), back->forward(speed, tod)));
  fs::remove(path);
  EXPECT_THROW(TseCheckpointReader("/nonexistent/ckpt.pt"), InputError);
}

TseTrainSetup MakeSetup(const std::string& dir, int epochs) {
  TseTrainSetup s;
  s.model = Small();
  s.train.epochs = epochs;
  s.train.batch_size = 16;
  s.train.warmup_steps = 5;
  s.train.learning_rate = 3e-3;
  s.train.checkpoint_every_epochs = 0;
  s.train.val_fraction = 0.25;
  s.run_dir = dir;
  s.config_text = "# test\n";
  s.progress = false;
  return s;
}

// Columns of metrics.csv without the timing ones (samples_per_s, wall_s).
std::string MetricsWithoutTimes(const std::string& dir) {
  std::ifstream in(fs::path(dir) / "metrics.csv");
  std::string line, out;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    for (int k = 0; k < 4 && std::getline(ss, c, ','); ++k) out += c + ",";
    out += "\n";
  }
  return out;
}

TEST(TseTrainer, ExactResume) {
  const tse::TseDataset d = MovingDays(8);
  const std::string a = TempDir("straight"), b = TempDir("resumed");
  {
    TseTrainer t(MakeSetup(a, 3), d);
    const TseTrainOutcome r = t.Run(false);
    ASSERT_EQ(r.epochs, 3) << r.message;
  }
  {
    TseTrainer t(MakeSetup(b, 3), d);
    t.set_epoch_callback([](int64_t e) {
      if (e == 1) RequestStop();
    });
    const TseTrainOutcome r = t.Run(false);
    ClearStopRequest();
    ASSERT_TRUE(r.interrupted) << r.message;
    ASSERT_EQ(r.epochs, 1);
  }
  {
    TseTrainer t(MakeSetup(b, 3), d);
    const TseTrainOutcome r = t.Run(true);
    ASSERT_EQ(r.epochs, 3) << r.message;
  }
  TseCheckpointReader ra((fs::path(a) / "ckpt_3.pt").string());
  TseCheckpointReader rb((fs::path(b) / "ckpt_3.pt").string());
  FrontierTransformer ma = ra.MakeModel(), mb = rb.MakeModel();
  const auto pa = ma->named_parameters(), pb = mb->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& kv : pa) EXPECT_TRUE(torch::equal(kv.value(), pb[kv.key()])) << kv.key();
  EXPECT_EQ(ra.state().step, rb.state().step);
  EXPECT_EQ(MetricsWithoutTimes(a), MetricsWithoutTimes(b));
  EXPECT_TRUE(fs::exists(fs::path(a) / "best.pt"));
  EXPECT_TRUE(fs::exists(fs::path(a) / "eval.csv"));
  EXPECT_TRUE(fs::exists(fs::path(a) / "config.toml"));
  // A second new run into the same directory is refused.
  TseTrainer again(MakeSetup(a, 3), d);
  EXPECT_THROW(again.Run(false), InputError);
  fs::remove_all(a);
  fs::remove_all(b);
}

// A run written by the serialiser of e8a7d84 (tests/agents/tse/data/): tse_split stopped after
// epoch 1, its ckpt_1 re-serialised without the optimizer, tse_straight's ckpt_3.
const std::string kOld = std::string(VSL_SOURCE_DIR) + "/tests/agents/tse/data/";

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The fixtures' generator (docs/testing.md "Fixtures"): with VSL_WRITE_FIXTURES=1 it rewrites
// tests/agents/tse/data/ from today's trainer and serialiser; otherwise it is skipped.
TEST(TseCheckpoint, WritesTheFixtures) {
  if (std::getenv("VSL_WRITE_FIXTURES") == nullptr) GTEST_SKIP() << "VSL_WRITE_FIXTURES unset";
  const tse::TseDataset d = MovingDays(8);
  const std::string a = TempDir("fix_straight"), b = TempDir("fix_split");
  {
    TseTrainer t(MakeSetup(a, 3), d);
    ASSERT_EQ(t.Run(false).epochs, 3);
  }
  {
    TseTrainer t(MakeSetup(b, 3), d);
    t.set_epoch_callback([](int64_t e) {
      if (e == 1) RequestStop();
    });
    const TseTrainOutcome r = t.Run(false);
    ClearStopRequest();
    ASSERT_TRUE(r.interrupted) << r.message;
  }
  for (const char* dir : {"tse_straight", "tse_split"}) {
    fs::remove_all(kOld + dir);
    fs::create_directories(kOld + dir);
  }
  for (const char* f : {"ckpt_3.pt", "metrics.csv"})
    fs::copy_file(fs::path(a) / f, kOld + "tse_straight/" + f);
  for (const char* f : {"ckpt_1.pt", "config.toml", "eval.csv", "metrics.csv"})
    fs::copy_file(fs::path(b) / f, kOld + "tse_split/" + f);
  TseCheckpointReader r(kOld + "tse_split/ckpt_1.pt");
  FrontierTransformer m = r.MakeModel();
  std::ofstream(kOld + "tse_ckpt_1_no_optimizer.pt", std::ios::binary)
      << SerializeTseCheckpoint(r.arch(), r.contract(), *m, nullptr, r.state());
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(TseCheckpoint, TodaysFormatReserializesAndResumesExactly) {
  {
    TseCheckpointReader r(kOld + "tse_split/ckpt_1.pt");
    EXPECT_EQ(r.state().epoch, 1);
    FrontierTransformer m = r.MakeModel();
    EXPECT_EQ(SerializeTseCheckpoint(r.arch(), r.contract(), *m, nullptr, r.state()),
              ReadBytes(kOld + "tse_ckpt_1_no_optimizer.pt"));
  }
  const std::string dir = TempDir("old_format");
  fs::copy(kOld + "tse_split", dir, fs::copy_options::recursive);
  {
    TseTrainer t(MakeSetup(dir, 3), MovingDays(8));
    ASSERT_EQ(t.Run(true).epochs, 3);
  }
  TseCheckpointReader ra(kOld + "tse_straight/ckpt_3.pt");
  TseCheckpointReader rb((fs::path(dir) / "ckpt_3.pt").string());
  FrontierTransformer ma = ra.MakeModel(), mb = rb.MakeModel();
  for (const auto& kv : ma->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), mb->named_parameters()[kv.key()])) << kv.key();
  EXPECT_EQ(ra.state().step, rb.state().step);
  EXPECT_EQ(MetricsWithoutTimes(kOld + "tse_straight"), MetricsWithoutTimes(dir));
  fs::remove_all(dir);
}

std::string PythonWithTorch() {
  for (const char* py : {"/usr/bin/python3", "python3"}) {
    const std::string cmd = std::string(py) + " -c 'import torch' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return "";
}

TEST(TseExport, ReproducesTheNetworkAndLoadsInPython) {
  const tse::TseDataset d = MovingDays(8);
  const std::string dir = TempDir("export");
  TseTrainSetup s = MakeSetup(dir, 1);
  TseTrainer t(s, d);
  t.Run(false);
  const std::string ckpt = ResolveTseCheckpoint(dir);
  EXPECT_EQ(fs::path(ckpt).filename(), "best.pt");
  const std::string out = (fs::path(dir) / "predictor.pt").string();
  ExportTsePredictor(ckpt, out, "tse_model_test");
  TseCheckpointReader r(ckpt);
  FrontierTransformer net = r.MakeModel();
  net->eval();
  torch::jit::Module m = torch::jit::load(out);
  const torch::Tensor speed = torch::rand({6, kHist, kSegs}) * 30.0;
  const torch::Tensor tod = torch::full({6}, 25500.0, torch::kFloat64);
  torch::NoGradGuard ng;
  const torch::Tensor want = torch::sigmoid(net->forward(speed, tod));
  const torch::Tensor got = m.forward({speed, tod}).toTensor();
  EXPECT_LT((want - got).abs().max().item<double>(), 1e-5);
  EXPECT_EQ(m.attr("history_steps").toInt(), kHist);
  EXPECT_DOUBLE_EQ(m.attr("horizon_s").toDouble(), 180.0);
  EXPECT_EQ(m.attr("format_version").toInt(), kTsePredictorFormatVersion);
  EXPECT_LT(fs::file_size(out), 300u * 1024u);

  const std::string py = PythonWithTorch();
  if (py.empty()) {
    fs::remove_all(dir);
    GTEST_SKIP() << "no python3 with torch (Debian python3-torch) found";
  }
  const std::string cmd =
      py + " -c \"import torch; m=torch.jit.load('" + out +
      "'); s=m.segment_position_m.numel(); y=m(torch.full((2, m.history_steps, s), 20.0), "
      "torch.tensor([25000.0, 26000.0])); print(tuple(y.shape), m.history_steps, m.horizon_s, "
      "m.created_by, bool(((y >= 0) & (y <= 1)).all()))\" 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string text;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), p)) text += buf;
  EXPECT_EQ(pclose(p), 0) << text;
  EXPECT_EQ(text, "(2, 8) 3 180.0 tse_model_test True\n");
  fs::remove_all(dir);
}

TEST(TseTrainer, LearnsAMovingFrontier) {
  // Persistence is wrong on every sample with a frontier here; the model must learn the
  // movement. A few seconds of training on 24 days.
  const tse::TseDataset d = MovingDays(48);
  const std::string dir = TempDir("learn");
  TseTrainSetup s = MakeSetup(dir, 40);
  s.model.d_model = 16;
  s.model.ffn_dim = 32;
  s.model.dropout = 0.0;
  s.train.learning_rate = 3e-3;
  s.train.warmup_steps = 20;
  TseTrainer t(s, d);
  const TseTrainOutcome r = t.Run(false);
  EXPECT_GT(r.best_f1, 0.9) << r.message;
  fs::remove_all(dir);
}

TEST(TseOptions, ValidateNamesTheKey) {
  TseTrainOptions o;
  o.lr_schedule = "step";
  try {
    o.Validate();
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tse.train.lr_schedule"), std::string::npos);
  }
  o = TseTrainOptions{};
  EXPECT_DOUBLE_EQ(TseLearningRate(o, 100, 1000), 0.5e-3);  // warm-up
  EXPECT_DOUBLE_EQ(TseLearningRate(o, 800, 1000), 0.5e-3);  // sqrt(200 / 800)
}

}  // namespace
}  // namespace vsl::agents
