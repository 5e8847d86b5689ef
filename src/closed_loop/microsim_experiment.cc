#include "src/closed_loop/microsim_experiment.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

#include "src/closed_loop/process_pool.h"
#include "src/io/config.h"
#include "src/util/input_error.h"
#include "src/util/str_printf.h"

namespace vsl::closed_loop {
MicrosimExperiment LoadMicrosimExperiment(const std::string& config_path,
                                          const std::vector<std::string>& sets, bool no_figures) {
  MicrosimExperiment e;
  LoopSetup& setup = e.setup;
  io::Config cfg = io::Config::LoadFile(config_path, sets);
  setup.sim = microsim::ParseMicrosimOptions(cfg);
  // [action]: the bounds of sweep and of constants, in the policy's training units, and the
  // "off" band (issue 26: sweep adds constant:off, the guard is on by default).
  e.action = ParseMicrosimAction(cfg);
  setup.plan = ParseMicrosimPlan(cfg, setup.sim, e.action);
  if (auto t = cfg.root().GetTable("policy")) {
    setup.lane_scale = t->CheckRangeOpen("lane_scale", t->GetDouble("lane_scale", 4.0), 0.0, 1e3);
    e.policy_path = t->GetString("path", "");
    e.policy_path_where = t->Where("path");
  }
  cfg.IgnoreTables({"analysis"});  // `vsl analyze`'s (tools/analyze_cmd.cc), and the guard's
  cfg.CheckAllKeysUsed();
  e.config_toml = cfg.ToToml();
  setup.Validate(config_path);
  if (no_figures) setup.sim.output.figures = false;
  return e;
}

std::string ResolveMicrosimPolicy(const MicrosimExperiment& e, const std::string& cli_path) {
  if (!cli_path.empty()) return cli_path;
  if (e.policy_path.empty())
    throw InputError("--policy is required with --controller policy (or [policy] path)");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(e.policy_path, ec))
    throw InputError(e.policy_path_where + ": key 'policy.path': no file '" + e.policy_path +
                     "' (relative to the working directory " +
                     std::filesystem::current_path(ec).string() + "; --policy overrides it)");
  return e.policy_path;
}

std::vector<int64_t> ParseSeeds(const std::string& s) {
  std::vector<int64_t> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long long v = std::strtoll(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || v < 0 || v > 2147483647)
      throw InputError("--seeds: expected a comma-separated list of integers in [0, 2^31), got '" +
                       s + "'");
    if (std::find(out.begin(), out.end(), v) != out.end())
      throw InputError("--seeds: seed " + item + " given twice");
    out.push_back(v);
  }
  if (out.empty()) throw InputError("--seeds: empty list");
  return out;
}

std::string OutputStem(const std::string& out) {
  const std::string ext = ".h5";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0)
    return out.substr(0, out.size() - ext.size());
  return out;
}

std::vector<control::ControllerSpec> ExpandMicrosimControllers(
    const std::vector<std::string>& tokens, const MicrosimExperiment& e, int sweep_points,
    const std::string& config_path) {
  const double rho_lo = e.action.rho_b_min_veh_per_m, rho_hi = e.action.rho_b_max_veh_per_m;
  std::vector<control::ControllerSpec> controllers;
  for (const control::ControllerSpec& c : control::ParseControllers(tokens, "--controller")) {
    if (c.kind == control::ControllerKind::kSweep && !(rho_hi > rho_lo))
      throw InputError("--controller sweep: " + config_path +
                       " needs an [action] table with rho_b_min_veh_per_m < rho_b_max_veh_per_m");
    for (const control::ControllerSpec& x :
         control::ExpandSweep(c, rho_lo, rho_hi, sweep_points > 0 ? sweep_points : 7,
                              "--sweep-points", e.action.off_band_veh_per_m > 0.0)) {
      if (rho_hi > rho_lo)
        control::CheckConstantInBounds(
            x, rho_lo, rho_hi,
            "action.rho_b_min_veh_per_m / rho_b_max_veh_per_m of " + config_path);
      for (const control::ControllerSpec& d : controllers)
        if (d.name == x.name) throw InputError("--controller " + x.name + " given twice");
      controllers.push_back(x);
    }
  }
  if (!e.setup.sim.av.probe_speeds_mps.empty())
    for (const auto& c : controllers)
      if (c.kind != control::ControllerKind::kNone)
        throw InputError(config_path +
                         ": key 'av.probe_speeds_mps': probe runs fix every AV's "
                         "target; use --controller none, not " +
                         c.name);
  return controllers;
}

std::string FormatTimingLines(const std::string& c, int64_t seed, const microsim::RunMetrics& m,
                              const microsim::RunCounts& k, double wall_s) {
  return util::StrPrintf(
             "timing controller=%s seed=%lld wall_s=%.2f vehicle_steps=%lld "
             "vehicle_steps_per_s=%.4g departed=%lld pending_end=%lld pending_max=%lld\n",
             c.c_str(), static_cast<long long>(seed), wall_s,
             static_cast<long long>(m.vehicle_steps),
             wall_s > 0.0 ? static_cast<double>(m.vehicle_steps) / wall_s : 0.0,
             static_cast<long long>(k.departed), static_cast<long long>(k.pending_end),
             static_cast<long long>(k.pending_max)) +
         util::StrPrintf(
             "safety controller=%s seed=%lld collisions=%lld emergency_braking_av=%lld "
             "emergency_braking_human=%lld emergency_braking_severe=%lld emergency_stops=%lld "
             "max_decel_av_mps2=%.2f max_decel_human_mps2=%.2f collisions_av_collider=%lld "
             "collisions_av_victim=%lld failsafe_steps=%lld lane_change_steps=%lld halted_end=%lld "
             "zone_forced_steps=%lld zone_follow_steps=%lld\n",
             c.c_str(), static_cast<long long>(seed), static_cast<long long>(k.collisions),
             static_cast<long long>(k.emergency_braking_av),
             static_cast<long long>(k.emergency_braking_human),
             static_cast<long long>(k.emergency_braking_severe),
             static_cast<long long>(k.emergency_stops), k.max_decel_av_mps2, k.max_decel_human_mps2,
             static_cast<long long>(k.collisions_av_collider),
             static_cast<long long>(k.collisions_av_victim),
             static_cast<long long>(k.failsafe_steps), static_cast<long long>(k.lane_change_steps),
             static_cast<long long>(k.halted_end), static_cast<long long>(k.zone_forced_steps),
             static_cast<long long>(k.zone_follow_steps));
}

void RunOneMicrosim(const MicrosimExperiment& e, const control::ControllerSpec& c,
                    std::shared_ptr<control::BufferPolicy> learned, int64_t seed,
                    const std::string& out_path, bool quiet, FILE* out, FILE* err) {
  const LoopSetup& setup = e.setup;
  const std::string stem = OutputStem(out_path);
  if (learned) std::fprintf(err, "vsl microsim: policy %s\n", learned->Describe().c_str());
  ScratchDir work("vsl_microsim");
  microsim::RunRecord r = RunClosedLoop(setup, c, PolicyFor(setup, c, learned), seed, work.path());
  microsim::WriteRunH5(out_path, r, e.config_toml);
  if (setup.sim.output.figures) microsim::WriteRunFigures(stem, r);
  std::fprintf(out, "%s\n", microsim::FormatMetricsLine(c.name, r.metrics).c_str());
  std::fprintf(out, "%s", FormatTimingLines(c.name, r.seed, r.metrics, r.counts, r.wall_s).c_str());
  if (!quiet) {
    microsim::ControllerRuns row{c.name, {r.seed}, {r.metrics}};
    std::fprintf(out, "\n%s",
                 microsim::FormatComparisonTable({row}, setup.sim.output.paper_table).c_str());
  }
  std::fprintf(err, "vsl microsim: wrote %s%s\n", out_path.c_str(),
               setup.sim.output.figures ? (" and " + stem + ".{speed,edie}.png").c_str() : "");
}

namespace {

struct RunOf {
  std::string controller, out;
  int64_t seed;
};

// One child job per controller x seed (controller order, then seed order).
std::vector<ChildJob> FanOutJobs(const std::vector<control::ControllerSpec>& controllers,
                                 const std::vector<int64_t>& seeds, const FanOutRequest& q,
                                 const std::string& stem, const std::string& log_dir,
                                 std::vector<RunOf>* runs) {
  std::vector<ChildJob> all;
  for (const auto& c : controllers)
    for (int64_t sd : seeds) {
      const std::string name = c.tag() + ".s" + std::to_string(sd);
      ChildJob j;
      j.argv = {q.self,   "microsim", "--config",         q.config_path, "--controller",
                c.name,   "--seed",   std::to_string(sd), "--out",       stem + "." + name + ".h5",
                "--quiet"};
      for (const auto& st : q.sets) {
        j.argv.push_back("--set");
        j.argv.push_back(st);
      }
      if (c.needs_policy()) {
        j.argv.push_back("--policy");
        j.argv.push_back(q.policy_path);
      }
      if (q.no_figures) j.argv.push_back("--no-figures");
      j.log_path = log_dir + "/" + name + ".log";
      all.push_back(std::move(j));
      runs->push_back({c.name, stem + "." + name + ".h5", sd});
    }
  return all;
}

}  // namespace

void RunMicrosimFanOut(const MicrosimExperiment& e,
                       const std::vector<control::ControllerSpec>& controllers,
                       const std::vector<int64_t>& seeds, const FanOutRequest& request,
                       const std::string& out_path, bool quiet, FILE* out, FILE* err) {
  const std::string stem = OutputStem(out_path);
  ScratchDir logs("vsl_microsim_logs");
  std::vector<RunOf> runs;
  std::vector<ChildJob> all = FanOutJobs(controllers, seeds, request, stem, logs.path(), &runs);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int par =
      std::min<int>(static_cast<int>(all.size()), request.jobs > 0 ? request.jobs : cores);
  std::fprintf(err, "vsl microsim: %zu runs, %d at a time\n", all.size(), par);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t failed = 0;
  RunProcessPool(&all, par, [&](const ChildJob& j) {
    const std::size_t k = static_cast<std::size_t>(&j - all.data());
    if (!j.ok()) ++failed;
    std::fprintf(err, "vsl microsim: %s seed %lld %s\n", runs[k].controller.c_str(),
                 static_cast<long long>(runs[k].seed), j.ok() ? "done" : "FAILED");
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (failed > 0) {
    for (std::size_t k = 0; k < all.size(); ++k)
      if (!all[k].ok())
        std::fprintf(err, "vsl microsim: run %s seed %lld failed; its output:\n%s\n",
                     runs[k].controller.c_str(), static_cast<long long>(runs[k].seed),
                     all[k].Log().c_str());
    throw std::runtime_error(std::to_string(failed) + " of " + std::to_string(all.size()) +
                             " runs failed");
  }
  std::vector<microsim::ControllerRuns> rows;
  std::vector<std::string> files;
  for (const auto& c : controllers) rows.push_back({c.name, {}, {}});
  for (const RunOf& r : runs) {
    double w = 0.0;
    microsim::RunCounts k;
    const microsim::RunMetrics m = microsim::ReadRunMetrics(r.out, &w, &k);
    for (auto& row : rows)
      if (row.controller == r.controller) {
        row.seeds.push_back(r.seed);
        row.runs.push_back(m);
      }
    files.push_back(r.out);
    std::fprintf(out, "%s seed=%lld\n", microsim::FormatMetricsLine(r.controller, m).c_str(),
                 static_cast<long long>(r.seed));
    std::fprintf(out, "%s", FormatTimingLines(r.controller, r.seed, m, k, w).c_str());
  }
  microsim::WriteSummaryH5(out_path, rows, files, e.config_toml);
  std::fprintf(out, "all_runs wall_s=%.2f runs=%zu parallel=%d\n", wall, all.size(), par);
  if (!quiet)
    std::fprintf(out, "\n%s",
                 microsim::FormatComparisonTable(rows, e.setup.sim.output.paper_table).c_str());
  std::fflush(out);  // the lines above first, when stdout and stderr share a file
  std::fprintf(err, "vsl microsim: wrote %s (summary) and %zu run files %s.*.h5\n",
               out_path.c_str(), files.size(), stem.c_str());
}

}  // namespace vsl::closed_loop
