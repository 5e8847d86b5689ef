#include "envs/evaluation_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <utility>

#include "src/io/learning_curve.h"
#include "src/io/plot.h"
#include "src/util/input_error.h"
#include "src/util/str_printf.h"

namespace vsl::envs {
namespace {

namespace fs = std::filesystem;

// The controller's name in file names ("constant:0.12" -> "constant_0.12").
std::string Slug(const std::string& name) { return control::ControllerSpec{{}, 0.0, name}.tag(); }

// One episode's (frames, cells) field as a time-space heatmap (x = time, y = space).
void Heatmap(const std::string& path, const std::string& title, const EpisodeFields& e,
             const std::vector<double>& field, double vmax, bool with_avs) {
  const int frames = e.frames(), cells = e.cells();
  if (frames < 2 || cells < 1) return;
  std::vector<double> v(static_cast<size_t>(frames) * cells);
  for (int k = 0; k < frames; ++k)
    for (int j = 0; j < cells; ++j) v[static_cast<size_t>(k) * cells + j] = field[k * cells + j];
  io::HeatmapOptions opt;
  opt.title = title;
  opt.value_max = vmax;
  std::vector<std::vector<double>> ox, oy;
  if (with_avs) {
    // At most ~20 trajectories: more hide the field underneath.
    const size_t avs = e.av_ids.size();
    const size_t stride = std::max<size_t>(1, (avs + 19) / 20);
    for (size_t a = 0; a < avs; a += stride) {
      std::vector<double> xs(frames), ys(frames);
      for (int k = 0; k < frames; ++k) {
        xs[k] = e.t_s[k] / 60.0;
        ys[k] = e.av_position[k * avs + a] / 1000.0;
      }
      ox.push_back(std::move(xs));
      oy.push_back(std::move(ys));
    }
  }
  const double dx = cells > 1 ? e.x_m[1] - e.x_m[0] : 1.0;
  opt.y_label = "position (km)";
  io::WriteHeatmapPng(path, opt, v, frames, cells, e.t_s.front() / 60.0, e.t_s.back() / 60.0,
                      (e.x_m.front() - 0.5 * dx) / 1000.0, (e.x_m.back() + 0.5 * dx) / 1000.0, ox,
                      oy);
}

}  // namespace

int ReadSweepPoints(const io::Config& config, int cli_points) {
  int cfg_sweep = 7;
  if (auto ev = config.root().GetTable("eval")) {
    cfg_sweep = static_cast<int>(ev->GetInt("sweep_points", cfg_sweep));
    if (cfg_sweep < 2) ev->Fail("sweep_points", "must be >= 2");
  }
  const int points = cli_points == 0 ? cfg_sweep : cli_points;
  if (points < 2) throw InputError("--sweep-points: must be >= 2");
  return points;
}

uint64_t ReadTrainSeed(const io::Config& config, std::optional<uint64_t> cli_seed) {
  if (cli_seed) return *cli_seed;
  if (auto tr = config.root().GetTable("train"))
    if (tr->Has("seed")) return static_cast<uint64_t>(tr->GetInt("seed"));
  return 1;
}

std::vector<control::ControllerSpec> ParseEvalBaselines(std::vector<std::string> tokens,
                                                        bool have_policy, const EnvConfig& cfg,
                                                        int sweep_points,
                                                        const std::string& config_path) {
  if (tokens.empty())
    tokens =
        have_policy ? std::vector<std::string>{"none", "sweep"} : std::vector<std::string>{"none"};
  std::vector<control::ControllerSpec> specs;
  for (const control::ControllerSpec& c : control::ParseControllers(tokens, "--baseline")) {
    if (c.needs_policy())
      throw InputError("--baseline policy: the policy is given by --policy or --checkpoint");
    // The env clips actions to the bounds; a constant outside them would run as the bound
    // while its results carry the requested value, so it is refused instead.
    control::CheckConstantInBounds(
        c, cfg.action.rho_b_min_veh_per_m, cfg.action.rho_b_max_veh_per_m,
        "action.rho_b_min_veh_per_m / action.rho_b_max_veh_per_m of " + config_path);
    ExpandController(c, cfg, sweep_points);  // constant:off needs the "off" band
    specs.push_back(c);
  }
  return specs;
}

const EvalResult* FindResult(const std::vector<EvalResult>& results, const std::string& name) {
  for (const EvalResult& r : results)
    if (r.controller == name) return &r;
  return nullptr;
}

int WriteEvaluationFigures(const std::vector<EvalResult>& results, double vmax,
                           const std::string& dir_name, const std::string& stem,
                           const std::string& run_dir) {
  const fs::path dir(dir_name);
  fs::create_directories(dir);
  int written = 0;
  for (const auto& r : results) {
    if (r.fields.empty()) continue;
    const auto& e = r.fields.front();
    const std::string base = (dir / (stem + "_" + Slug(r.controller))).string();
    Heatmap(base + "_speed.png", "speed, " + r.controller + " (episode 0; AVs in black)", e,
            e.speed, vmax, true);
    bool any_target = false;
    for (double v : e.target_speed) any_target = any_target || std::isfinite(v);
    if (any_target) {
      std::vector<double> tgt = e.target_speed;
      for (double& v : tgt)
        if (!std::isfinite(v)) v = vmax;  // no target: shown as the speed limit
      Heatmap(base + "_target_speed.png", "target speed, " + r.controller + " (episode 0)", e, tgt,
              vmax, false);
      ++written;
    }
    ++written;
  }
  if (!run_dir.empty() &&
      io::WriteLearningCurvePng(run_dir, (dir / (stem + "_learning_curve.png")).string()))
    ++written;
  return written;
}

}  // namespace vsl::envs
