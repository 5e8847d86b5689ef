// `vsl microsim`: the paper's numerical experiment in SUMO (src/microsim, libsumo) with the
// runtime planner in the loop (src/planner: the same SpeedPlanner that `vsl plan` runs).
//
//   vsl microsim --config configs/microsim.toml --controller none|planner|mpc|constant:<rho_b>
//                [--controller ...] [--policy P.pt] [--seed S | --seeds 1,2,3] [--jobs N]
//                [--set k=v]... [--no-figures] --out M.h5
//
// Closed loop (here, not in src/microsim, DESIGN.md section 2): every observation.interval_s
// the simulation's INRIX-like segment speeds of the interval that ended latency_s ago and
// the AV pings of the last fusion window go into SpeedPlanner::Update; the lane plan's
// target speeds and ACC gaps go back to the AVs (Microsim::SetTargets). Until the first
// snapshot is published (latency + one interval) the AVs drive as humans.
//   none          no planner; the AVs drive as humans do;
//   planner       the TorchScript policy (--policy) picks rho_b where a standing bottleneck
//                 is identified;
//   constant:<r>  the same path with a constant policy rho_b = r.
//   mpc           the same path with the optimal planner (src/planner/mpc_planner.h, the
//                 config's [mpc] table) instead of the policy and the buffer design.
// Densities: the planner works on one lane ([fd] is a one-lane FD). The shipped policy
// was trained on a 4-lane PDE corridor where rho_b is veh/m over all lanes; its output
// (and constant:<r>, given in the same units so that constants and policy compare) is
// divided by policy.lane_scale (4) before the buffer design uses it. The observation is
// speeds (m/s), which need no scaling.
//
// One run (one controller, one seed) runs in this process and writes --out. Several runs
// (several --controller and/or --seeds) run as child processes of this binary, --jobs at a
// time (libsumo runs one simulation per process), each writing <out stem>.<c>.s<seed>.h5;
// --out then holds the summary (/runs). Bad input (config, controller, policy, output
// path) -> exit 2 before anything runs or is written.
#include <fcntl.h>
#include <spawn.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "src/io/atomic_file.h"
#include "src/io/config.h"
#include "src/microsim/microsim.h"
#include "src/microsim/output.h"
#include "src/microsim/scenario.h"
#include "src/model/input_error.h"
#include "src/planner/planner_options.h"
#include "src/planner/policy.h"
#include "src/planner/speed_planner.h"
#include "tools/commands.h"

extern char** environ;

namespace vsl::tools {
namespace {

namespace fs = std::filesystem;
using microsim::Microsim;
using microsim::MicrosimOptions;

enum class ControllerKind { kNone, kPlanner, kConstant, kMpc };

struct Controller {
  ControllerKind kind = ControllerKind::kNone;
  double rho_b = 0.0;  // kConstant, in the policy's (training) units
  std::string name;    // as printed: none, planner, constant:0.26
  std::string tag;     // in file names: none, planner, constant_0.26
};

Controller ParseController(const std::string& s) {
  Controller c;
  if (s == "none") {
    c.kind = ControllerKind::kNone;
  } else if (s == "planner") {
    c.kind = ControllerKind::kPlanner;
  } else if (s == "mpc") {
    c.kind = ControllerKind::kMpc;  // the optimal planner ([mpc] of the config), no policy
  } else if (s.rfind("constant:", 0) == 0) {
    const std::string v = s.substr(9);
    char* end = nullptr;
    const double r = std::strtod(v.c_str(), &end);
    if (v.empty() || end == nullptr || *end != '\0' || !std::isfinite(r) || !(r > 0.0))
      throw InputError("--controller " + s + ": constant:<rho_b> needs a finite rho_b > 0 (veh/m)");
    c.kind = ControllerKind::kConstant;
    c.rho_b = r;
    c.name = "constant:" + FormatValue(r);
    c.tag = "constant_" + FormatValue(r);
    return c;
  } else {
    throw InputError("--controller: unknown controller '" + s +
                     "' (expected none, planner, mpc or constant:<rho_b>)");
  }
  c.name = c.tag = s;
  return c;
}

// A fixed rho_b behind the BufferPolicy interface: `constant:<rho_b>` runs the planner's
// own path (identification, design) with no network.
class ConstantPolicy : public planner::BufferPolicy {
 public:
  explicit ConstantPolicy(double rho_b) : rho_b_(rho_b) {}
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return rho_b_; }
  double rho_b_max() const override { return rho_b_; }
  void Query(const float*, std::size_t batch, double* rho_b) override {
    std::fill(rho_b, rho_b + batch, rho_b_);
  }
  std::string Describe() const override { return "constant rho_b " + FormatValue(rho_b_); }

 private:
  double rho_b_;
  std::vector<double> obs_ = {0.0};
};

// Maps a policy trained on `scale` lanes to one lane: rho_b / scale (see header comment).
class LaneScaledPolicy : public planner::BufferPolicy {
 public:
  LaneScaledPolicy(std::shared_ptr<planner::BufferPolicy> inner, double scale)
      : inner_(std::move(inner)), scale_(scale) {}
  const std::vector<double>& obs_positions_m() const override { return inner_->obs_positions_m(); }
  double rho_b_min() const override { return inner_->rho_b_min() / scale_; }
  double rho_b_max() const override { return inner_->rho_b_max() / scale_; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override {
    inner_->Query(obs, batch, rho_b);
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] /= scale_;
  }
  std::string Describe() const override {
    return inner_->Describe() + ", rho_b / " + FormatValue(scale_) + " (one lane)";
  }

 private:
  std::shared_ptr<planner::BufferPolicy> inner_;
  double scale_;
};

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

std::string Stem(const std::string& out) {
  const std::string ext = ".h5";
  if (out.size() > ext.size() && out.compare(out.size() - ext.size(), ext.size(), ext) == 0)
    return out.substr(0, out.size() - ext.size());
  return out;
}

// A scratch directory for SUMO's inputs and logs, removed with the object.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/vsl_microsim_XXXXXX";
    if (::mkdtemp(tmpl.data()) == nullptr)
      throw std::runtime_error("cannot create a temporary directory in " + tmpl);
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

struct Setup {
  MicrosimOptions sim;
  planner::PlannerOptions plan;
  double lane_scale = 4.0;
  std::shared_ptr<planner::BufferPolicy> policy;  // TorchPolicy, when a planner run needs it
  std::string config_toml;
};

std::shared_ptr<planner::BufferPolicy> PolicyFor(const Controller& c, const Setup& s) {
  std::shared_ptr<planner::BufferPolicy> p;
  if (c.kind == ControllerKind::kPlanner) p = s.policy;
  if (c.kind == ControllerKind::kConstant) p = std::make_shared<ConstantPolicy>(c.rho_b);
  if (!p) return nullptr;
  return std::make_shared<LaneScaledPolicy>(p, s.lane_scale);
}

microsim::RunRecord RunOne(const Setup& s, const Controller& c, int64_t seed) {
  TempDir work;
  const auto t0 = std::chrono::steady_clock::now();
  Microsim sim(s.sim, seed, work.path());
  std::unique_ptr<planner::SpeedPlanner> sp;
  if (c.kind == ControllerKind::kMpc)
    sp = std::make_unique<planner::SpeedPlanner>(s.plan, planner::PlannerKind::kMpc, nullptr);
  else if (c.kind != ControllerKind::kNone)
    sp = std::make_unique<planner::SpeedPlanner>(s.plan, PolicyFor(c, s));
  microsim::TargetLog log;
  if (sp) log.grid_m = sp->grid();
  const double interval = s.sim.observation.interval_s, latency = s.sim.observation.latency_s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double next = interval;
  planner::Plan plan;
  while (!sim.done()) {
    sim.Step();
    if (!sp || sim.time_s() < next - 1e-9) continue;
    const double now = next;
    next += interval;
    const double t_data = now - latency;
    if (t_data < interval - 1e-9) continue;  // the first snapshot is not published yet
    planner::TseSnapshot snap;
    snap.time_s = t_data;
    snap.source = "microsim snapshot t=" + FormatValue(t_data) + " s";
    sim.SegmentSpeeds(t_data, &snap.position_m, &snap.speed_mps);
    std::vector<planner::Ping> pings;
    for (const auto& p : sim.Pings(now - s.plan.fusion_window_s, now))
      pings.push_back({p.vehicle_id, p.time_s, p.position_m, s.plan.lane_nums[0], p.speed_mps});
    sp->Update(snap, pings, now, &plan);
    const planner::LanePlan& L = plan.lanes[0];
    microsim::TargetProfile tp;
    tp.x_m = plan.grid_x;
    tp.speed_mps = L.target_mps;
    tp.max_headway = L.max_headway;
    sim.SetTargets(tp);
    log.t_s.push_back(now);
    log.target_mps.insert(log.target_mps.end(), L.target_mps.begin(), L.target_mps.end());
    for (int g : L.max_headway) log.max_headway.push_back(g);
    log.rho_b_veh_per_m.push_back(L.policy_queried ? L.rho_b_veh_per_m : nan);
    log.bottleneck_m.push_back(
        L.bottleneck.standing_bottleneck_m ? *L.bottleneck.standing_bottleneck_m : nan);
    const bool buf = L.design.has_buffer();
    log.buffer_start_m.push_back(buf ? L.design.buffer_start_m : nan);
    log.buffer_speed_mps.push_back(buf ? L.design.buffer_speed_mps : nan);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return microsim::MakeRunRecord(sim, c.name, seed, wall, std::move(log));
}

void PrintTiming(const Controller& c, int64_t seed, const microsim::RunMetrics& m,
                 const microsim::RunCounts& k, double wall_s) {
  std::printf(
      "timing controller=%s seed=%lld wall_s=%.2f vehicle_steps=%lld "
      "vehicle_steps_per_s=%.4g departed=%lld pending_end=%lld pending_max=%lld\n",
      c.name.c_str(), static_cast<long long>(seed), wall_s, static_cast<long long>(m.vehicle_steps),
      wall_s > 0.0 ? static_cast<double>(m.vehicle_steps) / wall_s : 0.0,
      static_cast<long long>(k.departed), static_cast<long long>(k.pending_end),
      static_cast<long long>(k.pending_max));
  std::printf(
      "safety controller=%s seed=%lld collisions=%lld emergency_braking_av=%lld "
      "emergency_braking_human=%lld emergency_braking_severe=%lld emergency_stops=%lld "
      "max_decel_av_mps2=%.2f max_decel_human_mps2=%.2f collisions_av_collider=%lld "
      "collisions_av_victim=%lld failsafe_steps=%lld\n",
      c.name.c_str(), static_cast<long long>(seed), static_cast<long long>(k.collisions),
      static_cast<long long>(k.emergency_braking_av),
      static_cast<long long>(k.emergency_braking_human),
      static_cast<long long>(k.emergency_braking_severe),
      static_cast<long long>(k.emergency_stops), k.max_decel_av_mps2, k.max_decel_human_mps2,
      static_cast<long long>(k.collisions_av_collider),
      static_cast<long long>(k.collisions_av_victim), static_cast<long long>(k.failsafe_steps));
}

}  // namespace

int RunMicrosim(int argc, char** argv) {
  CLI::App app{
      "The paper's numerical experiment in SUMO (libsumo): IDM humans, AVs that "
      "follow the runtime planner, a weaving-zone bottleneck; the paper's metrics",
      "vsl microsim"};
  std::string config_path, out_path, policy_path, seeds_str;
  std::vector<std::string> sets, controller_strs;
  int64_t seed = 1;
  int jobs = 0;
  bool no_figures = false, quiet = false;
  app.add_option("--config", config_path, "microsim config (TOML), e.g. configs/microsim.toml");
  app.add_option("--controller", controller_strs,
                 "none | planner | mpc | constant:<rho_b> (repeatable; rho_b in the policy's "
                 "training units, veh/m over policy.lane_scale lanes)");
  app.add_option("--policy", policy_path, "TorchScript policy (vsl export); needed by planner");
  auto* seed_opt = app.add_option("--seed", seed, "SUMO seed of a single run (default 1)");
  auto* seeds_opt = app.add_option("--seeds", seeds_str, "comma-separated seeds, one process each");
  seed_opt->excludes(seeds_opt);
  app.add_option("--jobs", jobs, "parallel runs (default: one per core)")
      ->check(CLI::Range(0, 256));
  app.add_option("--set", sets, "dotted.key=value config override");
  app.add_option("--out", out_path, "HDF5 record (one run) or summary (several runs)");
  app.add_flag("--no-figures", no_figures, "skip the PNG figures");
  app.add_flag("--quiet", quiet, "no comparison table (the machine-readable lines only)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& err) {
    return app.exit(err) == 0 ? 0 : 2;
  }
  if (config_path.empty()) throw InputError("--config is required");
  if (out_path.empty()) throw InputError("--out is required");
  if (controller_strs.empty())
    throw InputError("--controller is required (none, planner, mpc or constant:<rho_b>)");
  std::vector<Controller> controllers;
  for (const auto& s : controller_strs) {
    Controller c = ParseController(s);
    for (const auto& e : controllers)
      if (e.name == c.name) throw InputError("--controller " + s + " given twice");
    controllers.push_back(c);
  }
  const std::vector<int64_t> seeds =
      seeds_str.empty() ? std::vector<int64_t>{seed} : ParseSeeds(seeds_str);
  if (seed < 0 || seed > 2147483647) throw InputError("--seed must be in [0, 2^31)");

  Setup setup;
  io::Config cfg = io::Config::LoadFile(config_path, sets);
  setup.sim = microsim::ParseMicrosimOptions(cfg);
  setup.plan = planner::ParsePlannerOptions(cfg);
  if (auto t = cfg.root().GetTable("policy")) {
    setup.lane_scale = t->CheckRangeOpen("lane_scale", t->GetDouble("lane_scale", 4.0), 0.0, 1e3);
  }
  cfg.CheckAllKeysUsed();
  setup.config_toml = cfg.ToToml();
  if (setup.plan.lane_nums.size() != 1)
    throw InputError(config_path +
                     ": key 'planner.lanes': the microsim corridor has one lane, got " +
                     std::to_string(setup.plan.lane_nums.size()));
  if (setup.plan.start_m < 0.0 || setup.plan.end_m > setup.sim.length_m)
    throw InputError(config_path + ": key 'planner.end_m': the planner corridor [" +
                     FormatValue(setup.plan.start_m) + ", " + FormatValue(setup.plan.end_m) +
                     "] must lie inside the simulated corridor [0, corridor.length_m = " +
                     FormatValue(setup.sim.length_m) + "]");
  if (setup.plan.max_snapshot_age_s > 0.0 &&
      setup.sim.observation.latency_s > setup.plan.max_snapshot_age_s)
    throw InputError(
        config_path +
        ": key 'observation.latency_s': " + FormatValue(setup.sim.observation.latency_s) +
        " s exceeds planner.max_snapshot_age_s = " + FormatValue(setup.plan.max_snapshot_age_s) +
        " s: every snapshot would be stale");
  if (no_figures) setup.sim.output.figures = false;
  if (!setup.sim.av.probe_speeds_mps.empty())
    for (const auto& c : controllers)
      if (c.kind != ControllerKind::kNone)
        throw InputError(config_path + ": key 'av.probe_speeds_mps': probe runs fix every AV's "
                         "target; use --controller none, not " + c.name);

  const bool need_policy = std::any_of(controllers.begin(), controllers.end(), [](const auto& c) {
    return c.kind == ControllerKind::kPlanner;
  });
  if (need_policy && policy_path.empty())
    throw InputError("--policy is required with --controller planner");
  if (!need_policy && !policy_path.empty())
    std::fprintf(stderr, "vsl microsim: --policy is not used without --controller planner\n");
  if (need_policy) {
    planner::TorchPolicy::SetThreads(1);
    setup.policy = planner::TorchPolicy::Load(policy_path);
  }
  // The planner checks the policy against the corridor (obs offsets) on construction.
  for (const auto& c : controllers) {
    if (c.kind == ControllerKind::kMpc)
      planner::SpeedPlanner probe(setup.plan, planner::PlannerKind::kMpc, nullptr);
    else if (c.kind != ControllerKind::kNone)
      planner::SpeedPlanner probe(setup.plan, PolicyFor(c, setup));
  }
  io::CheckOutputPathWritable(out_path, "--out");
  const std::string stem = Stem(out_path);

  // One run: in this process.
  if (controllers.size() == 1 && seeds.size() == 1) {
    const Controller& c = controllers[0];
    if (setup.policy)
      std::fprintf(stderr, "vsl microsim: policy %s\n", setup.policy->Describe().c_str());
    microsim::RunRecord r = RunOne(setup, c, seeds[0]);
    microsim::WriteRunH5(out_path, r, setup.config_toml);
    if (setup.sim.output.figures) microsim::WriteRunFigures(stem, r);
    std::printf("%s\n", microsim::FormatMetricsLine(c.name, r.metrics).c_str());
    PrintTiming(c, r.seed, r.metrics, r.counts, r.wall_s);
    if (!quiet) {
      microsim::ControllerRuns row{c.name, {r.seed}, {r.metrics}};
      std::printf("\n%s", microsim::FormatComparisonTable({row}).c_str());
    }
    std::fprintf(stderr, "vsl microsim: wrote %s%s\n", out_path.c_str(),
                 setup.sim.output.figures ? (" and " + stem + ".{speed,edie}.png").c_str() : "");
    return 0;
  }

  // Several runs: one child process per (controller, seed), --jobs at a time.
  struct Job {
    const Controller* c;
    int64_t seed;
    std::string out, log;
    pid_t pid = 0;
    int status = 0;
  };
  TempDir logs;
  std::vector<Job> all;
  for (const auto& c : controllers)
    for (int64_t s : seeds)
      all.push_back({&c, s, stem + "." + c.tag + ".s" + std::to_string(s) + ".h5",
                     logs.path() + "/" + c.tag + ".s" + std::to_string(s) + ".log"});
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int par = std::min<int>(static_cast<int>(all.size()), jobs > 0 ? jobs : cores);
  std::fprintf(stderr, "vsl microsim: %zu runs, %d at a time\n", all.size(), par);
  const auto t0 = std::chrono::steady_clock::now();
  std::string self = fs::read_symlink("/proc/self/exe").string();
  std::size_t next = 0, running = 0, failed = 0;
  std::map<pid_t, Job*> live;
  auto spawn = [&](Job& j) {
    std::vector<std::string> args = {self,           "microsim", "--config", config_path,
                                     "--controller", j.c->name,  "--seed",   std::to_string(j.seed),
                                     "--out",        j.out,      "--quiet"};
    for (const auto& s : sets) {
      args.push_back("--set");
      args.push_back(s);
    }
    if (j.c->kind == ControllerKind::kPlanner) {
      args.push_back("--policy");
      args.push_back(policy_path);
    }
    if (no_figures) args.push_back("--no-figures");
    std::vector<char*> av;
    for (auto& a : args) av.push_back(a.data());
    av.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, j.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = posix_spawn(&j.pid, self.c_str(), &fa, nullptr, av.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0)
      throw std::runtime_error("cannot start a child run: " + std::string(std::strerror(rc)));
    live[j.pid] = &j;
    ++running;
  };
  while (next < all.size() || running > 0) {
    while (running < static_cast<std::size_t>(par) && next < all.size()) spawn(all[next++]);
    int st = 0;
    const pid_t pid = ::waitpid(-1, &st, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("waitpid failed");
    }
    auto it = live.find(pid);
    if (it == live.end()) continue;
    Job& j = *it->second;
    live.erase(it);
    --running;
    j.status = st;
    const bool ok = WIFEXITED(st) && WEXITSTATUS(st) == 0;
    if (!ok) ++failed;
    std::fprintf(stderr, "vsl microsim: %s seed %lld %s\n", j.c->name.c_str(),
                 static_cast<long long>(j.seed), ok ? "done" : "FAILED");
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (failed > 0) {
    for (const Job& j : all)
      if (!(WIFEXITED(j.status) && WEXITSTATUS(j.status) == 0)) {
        std::ifstream f(j.log);
        std::stringstream ss;
        ss << f.rdbuf();
        std::fprintf(stderr, "vsl microsim: run %s seed %lld failed; its output:\n%s\n",
                     j.c->name.c_str(), static_cast<long long>(j.seed), ss.str().c_str());
      }
    throw std::runtime_error(std::to_string(failed) + " of " + std::to_string(all.size()) +
                             " runs failed");
  }
  std::vector<microsim::ControllerRuns> rows;
  std::vector<std::string> files;
  for (const auto& c : controllers) rows.push_back({c.name, {}, {}});
  for (const Job& j : all) {
    double w = 0.0;
    microsim::RunCounts k;
    const microsim::RunMetrics m = microsim::ReadRunMetrics(j.out, &w, &k);
    for (auto& r : rows)
      if (r.controller == j.c->name) {
        r.seeds.push_back(j.seed);
        r.runs.push_back(m);
      }
    files.push_back(j.out);
    std::printf("%s seed=%lld\n", microsim::FormatMetricsLine(j.c->name, m).c_str(),
                static_cast<long long>(j.seed));
    PrintTiming(*j.c, j.seed, m, k, w);
  }
  microsim::WriteSummaryH5(out_path, rows, files, setup.config_toml);
  std::printf("all_runs wall_s=%.2f runs=%zu parallel=%d\n", wall, all.size(), par);
  if (!quiet) std::printf("\n%s", microsim::FormatComparisonTable(rows).c_str());
  std::fflush(stdout);  // the lines above first, when stdout and stderr share a file
  std::fprintf(stderr, "vsl microsim: wrote %s (summary) and %zu run files %s.*.h5\n",
               out_path.c_str(), files.size(), stem.c_str());
  return 0;
}

}  // namespace vsl::tools
