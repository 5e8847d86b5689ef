#include "src/io/learning_curve.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace vsl::io {

namespace fs = std::filesystem;

std::vector<LineSeries> ReadLearningCurve(const std::string& run_dir) {
  const fs::path metrics = fs::path(run_dir) / "metrics.csv";
  if (!fs::exists(metrics)) return {};
  std::ifstream in(metrics);
  std::string header;
  if (!std::getline(in, header)) return {};
  std::vector<std::string> cols;
  {
    std::stringstream ss(header);
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(c);
  }
  auto col = [&](const std::string& name) {
    return static_cast<int>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  const int c_steps = col("steps"), c_ret = col("mean_return");
  LineSeries ret{"mean episode return (training)", {}, {}};
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(c);
    auto get = [&](int i) {
      return i < static_cast<int>(f.size()) ? std::strtod(f[i].c_str(), nullptr) : NAN;
    };
    const double steps = get(c_steps);
    if (c_ret < static_cast<int>(cols.size())) {
      ret.x.push_back(steps);
      ret.y.push_back(get(c_ret));
    }
  }
  std::vector<LineSeries> series;
  if (!ret.x.empty()) series.push_back(ret);
  // Evaluation returns, if the trainer wrote them.
  const fs::path eval = fs::path(run_dir) / "eval.csv";
  if (fs::exists(eval)) {
    std::ifstream ein(eval);
    std::string h;
    std::getline(ein, h);
    std::vector<std::string> ec;
    std::stringstream hs(h);
    std::string c;
    while (std::getline(hs, c, ',')) ec.push_back(c);
    const int es = static_cast<int>(std::find(ec.begin(), ec.end(), "steps") - ec.begin());
    int er = static_cast<int>(std::find(ec.begin(), ec.end(), "mean_return") - ec.begin());
    if (er == static_cast<int>(ec.size()))
      er = static_cast<int>(std::find(ec.begin(), ec.end(), "eval_return") - ec.begin());
    LineSeries evs{"mean episode return (deterministic evaluation)", {}, {}};
    while (std::getline(ein, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      while (std::getline(ss, c, ',')) f.push_back(c);
      if (es < static_cast<int>(f.size()) && er < static_cast<int>(f.size())) {
        evs.x.push_back(std::strtod(f[es].c_str(), nullptr));
        evs.y.push_back(std::strtod(f[er].c_str(), nullptr));
      }
    }
    if (!evs.x.empty()) series.push_back(evs);
  }
  return series;
}

bool WriteLearningCurvePng(const std::string& run_dir, const std::string& out_png) {
  const std::vector<LineSeries> series = ReadLearningCurve(run_dir);
  if (series.empty()) return false;
  LinePlotOptions opt;
  opt.title = "learning curve: " + run_dir;
  opt.x_label = "environment steps";
  opt.y_label = "episode return";
  WriteLinePlotPng(out_png, opt, series);
  return true;
}

}  // namespace vsl::io
