// The learning curve of a run directory: the series read from metrics.csv and eval.csv, the
// missing-file and missing-column cases, and the PNG written only when there is a series.
#include "src/io/learning_curve.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace vsl::io {
namespace {

namespace fs = std::filesystem;

std::string RunDir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("vsl_curve_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(LearningCurve, TrainingAndEvaluationSeries) {
  const std::string dir = RunDir("both");
  Write(dir + "/metrics.csv", "update,steps,mean_return,wall_s\n1,256,-3.5,0.1\n2,512,-2.25\n");
  Write(dir + "/eval.csv", "update,steps,eval_return\n2,512,-1.5\n3\n");
  const std::vector<LineSeries> s = ReadLearningCurve(dir);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].label, "mean episode return (training)");
  EXPECT_EQ(s[0].x, (std::vector<double>{256, 512}));
  EXPECT_EQ(s[0].y, (std::vector<double>{-3.5, -2.25}));
  EXPECT_EQ(s[1].label, "mean episode return (deterministic evaluation)");
  EXPECT_EQ(s[1].x, (std::vector<double>{512}));  // the short row is skipped
  EXPECT_EQ(s[1].y, (std::vector<double>{-1.5}));
  const std::string png = dir + "/curve.png";
  EXPECT_TRUE(WriteLearningCurvePng(dir, png));
  EXPECT_GT(fs::file_size(png), 0u);
  fs::remove_all(dir);
}

TEST(LearningCurve, NothingWithoutMetricsOrColumns) {
  const std::string dir = RunDir("none");
  Write(dir + "/eval.csv", "update,steps,mean_return\n1,10,2\n");
  EXPECT_TRUE(ReadLearningCurve(dir).empty());  // no metrics.csv: no curve at all
  Write(dir + "/metrics.csv", "update,steps\n1,10\n");
  const std::vector<LineSeries> s = ReadLearningCurve(dir);
  ASSERT_EQ(s.size(), 1u);  // no mean_return column: evaluation only
  EXPECT_EQ(s[0].y, (std::vector<double>{2}));
  fs::remove(dir + "/eval.csv");
  EXPECT_FALSE(WriteLearningCurvePng(dir, dir + "/curve.png"));
  EXPECT_FALSE(fs::exists(dir + "/curve.png"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vsl::io
