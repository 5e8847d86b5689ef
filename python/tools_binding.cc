// vsl.analyze, vsl.plan, vsl.evaluate and vsl.Policy: the commands' library calls
// (envs/corridor_analysis.h, src/closed_loop/microsim_analysis.h, src/planner/one_shot.h,
// envs/evaluation.h, src/planner/policy.h, envs/env_bench.h) with Python values in and out. The
// long C++ work runs with the GIL released.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "envs/corridor_analysis.h"
#include "envs/env_bench.h"
#include "envs/evaluation.h"
#include "python/bindings.h"
#include "src/closed_loop/microsim_analysis.h"
#include "src/control/control_options.h"
#include "src/control/controller.h"
#include "src/io/key_value_report.h"
#include "src/planner/one_shot.h"
#include "src/planner/plan_output.h"
#include "src/planner/policy.h"

namespace py = pybind11;

namespace vsl::python {
namespace {

// A report as a dict: one key per single-field line (float, int, str, or a (lo, hi) tuple
// for a pair), one list of row dicts per row group ("meter_table", "severity").
py::object FieldValue(const io::ReportField& f) {
  switch (f.kind) {
    case io::ReportField::Kind::kInteger:
      return py::int_(static_cast<long>(f.a));
    case io::ReportField::Kind::kText:
      return py::str(f.text);
    case io::ReportField::Kind::kPair:
      return py::make_tuple(f.a, f.b);
    case io::ReportField::Kind::kNumber:
      break;
  }
  return py::float_(f.a);
}

py::dict ReportToDict(const io::KeyValueReport& report) {
  py::dict d;
  for (const io::ReportLine& line : report.lines()) {
    if (line.group.empty()) {
      for (const io::ReportField& f : line.fields) d[f.key.c_str()] = FieldValue(f);
      continue;
    }
    py::dict row;
    for (const io::ReportField& f : line.fields) row[f.key.c_str()] = FieldValue(f);
    if (!d.contains(line.group.c_str())) d[line.group.c_str()] = py::list();
    d[line.group.c_str()].cast<py::list>().append(row);
  }
  return d;
}

py::dict Analyze(const std::string& config, const py::dict& overrides, double speed_step) {
  const io::Config cfg = LoadConfig(config, overrides);
  io::KeyValueReport report;
  {
    py::gil_scoped_release release;
    report = closed_loop::IsMicrosimConfig(cfg)
                 ? closed_loop::AnalyzeMicrosimCorridor(cfg, config, speed_step)
                 : envs::AnalyzeEnvCorridor(cfg, config, speed_step);
  }
  py::dict d = ReportToDict(report);
  d["text"] = report.Format();  // what `vsl analyze` prints, byte for byte
  return d;
}

using PolicyPtr = std::shared_ptr<planner::TorchPolicy>;

// policy: None, a path, or a vsl.Policy.
PolicyPtr PolicyArg(const py::object& policy) {
  if (policy.is_none()) return nullptr;
  if (py::isinstance<planner::TorchPolicy>(policy)) return policy.cast<PolicyPtr>();
  planner::TorchPolicy::SetThreads(1);
  return PolicyPtr(planner::TorchPolicy::Load(py::str(policy)));
}

py::dict Plan(const std::string& config, const std::string& tse, const py::object& policy,
              const std::string& controller, const std::optional<std::string>& pings,
              std::optional<double> now, const py::dict& overrides,
              const std::optional<std::string>& out,
              const std::optional<std::string>& out_profile) {
  const control::ControllerSpec spec = planner::ParsePlanController(controller, !policy.is_none());
  io::Config cfg = LoadConfig(config, overrides);
  const control::ControlOptions opts = control::ParseControlOptions(cfg);
  cfg.CheckAllKeysUsed();
  const PolicyPtr loaded = PolicyArg(policy);
  std::optional<planner::OneShotResult> shot;
  std::string json, profile;
  {
    py::gil_scoped_release release;
    const planner::PlannerSetup setup = planner::SetUpPlanner(opts, spec, "", loaded);
    control::ControlPipeline pipeline = planner::MakePlannerPipeline(opts, setup);
    planner::OneShotRequest request;
    request.tse_path = tse;
    request.pings_path = pings.value_or("");
    request.now = now;
    shot = planner::PlanOnce(pipeline, setup.policy.get(), opts, request);
    if (out) planner::WritePlanOutputs(shot->plan, *out, out_profile.value_or(""), cfg.ToToml());
    json = planner::PlanToJson(shot->plan);
    profile = planner::PlanProfileCsv(shot->plan);
  }
  py::dict d;
  d["json"] = json;
  d["records"] = py::module_::import("json").attr("loads")(json);
  d["profile_csv"] = profile;
  d["grid_x_m"] = py::array_t<double>(shot->plan.grid_x.size(), shot->plan.grid_x.data());
  py::list lanes;
  for (const control::LanePlan& l : shot->plan.lanes) {
    py::dict lane;
    lane["lane_num"] = l.lane_num;
    lane["raw_mps"] = py::array_t<double>(l.raw_mps.size(), l.raw_mps.data());
    lane["fused_mps"] = py::array_t<double>(l.fused_mps.size(), l.fused_mps.data());
    lane["smoothed_mps"] = py::array_t<double>(l.smoothed_mps.size(), l.smoothed_mps.data());
    lane["target_mps"] = py::array_t<double>(l.target_mps.size(), l.target_mps.data());
    lanes.append(lane);
  }
  d["lanes"] = lanes;
  d["snapshots"] = shot->tse.snapshots.size();
  d["policy_queries"] = shot->plan.policy_queries;
  d["latency_ms"] = shot->latency_ms;
  return d;
}

// The metrics an evaluation and each of its episodes share (envs/evaluation.h).
template <class Metrics>
py::dict MetricsToDict(const Metrics& m) {
  py::dict d;
  d["throughput_veh_per_h"] = m.throughput_veh_per_h;
  d["mean_speed_mps"] = m.mean_speed_mps;
  d["speed_std_mps"] = m.speed_std_mps;
  d["travel_time_h"] = m.travel_time_h;
  d["queue_veh_h"] = m.queue_veh_h;
  d["episode_return"] = m.episode_return;
  return d;
}

py::dict EvalToDict(const envs::EvalResult& r) {
  py::dict d = MetricsToDict(r);
  d["controller"] = r.controller;
  d["line"] = envs::FormatEvalLine(r);  // the line `vsl evaluate` prints
  py::list eps;
  for (const envs::EpisodeSummary& e : r.episodes) {
    py::dict de = MetricsToDict(e);
    de["discharged_veh"] = e.discharged_veh;
    eps.append(de);
  }
  d["episodes"] = eps;
  return d;
}

// controller: a registry name (none, constant:<rho_b>, sweep, mpc), or "policy" with
// policy = a vsl.Policy / path / Python callable obs[n, obs_dim] -> rho_b[n].
py::list Evaluate(const std::string& config, const std::string& controller, int episodes,
                  uint64_t seed, const py::object& policy, const py::dict& overrides, int threads,
                  int sweep_points) {
  const envs::EnvConfig env_cfg = LoadEnvConfig(config, overrides);
  if (episodes < 1) throw py::value_error("evaluate: episodes must be >= 1");
  const control::ControllerSpec spec = control::ParseController(controller, "controller");
  py::list results;
  if (!spec.needs_policy()) {
    control::CheckConstantInBounds(
        spec, env_cfg.action.rho_b_min_veh_per_m, env_cfg.action.rho_b_max_veh_per_m,
        "action.rho_b_min_veh_per_m / action.rho_b_max_veh_per_m of " + config);
    std::vector<envs::EvalResult> rs;
    {
      py::gil_scoped_release release;
      rs = envs::RunBaseline(env_cfg, spec, sweep_points, episodes, seed, threads, false);
    }
    for (const envs::EvalResult& r : rs) results.append(EvalToDict(r));
    return results;
  }
  if (policy.is_none()) throw py::value_error("evaluate: controller 'policy' needs policy=");
  envs::Controller ctl;
  PolicyPtr torch_policy;
  if (PyCallable_Check(policy.ptr()) && !py::isinstance<planner::TorchPolicy>(policy)) {
    // A Python policy: called with the GIL, from whichever thread runs the episodes.
    ctl = [policy](const std::vector<float>& obs, int n, int d, std::vector<float>* a) {
      py::gil_scoped_acquire acquire;
      py::array_t<float> o({n, d}, obs.data());
      py::array_t<float, py::array::c_style | py::array::forcecast> act = policy(o);
      if (act.size() != n) throw py::value_error("evaluate: the policy must return n actions");
      a->assign(act.data(), act.data() + n);
    };
  } else {
    torch_policy = PolicyArg(policy);
    envs::CheckObservationOffsets(torch_policy->obs_positions_m(), env_cfg, torch_policy->path(),
                                  config);
    ctl = envs::PolicyController(torch_policy.get());
  }
  envs::EvalResult r;
  {
    py::gil_scoped_release release;
    r = envs::RunEpisodes(env_cfg, "policy", &ctl, episodes, seed, threads, false);
  }
  results.append(EvalToDict(r));
  return results;
}

py::array_t<double> QueryPolicy(
    planner::TorchPolicy& p,
    const py::array_t<float, py::array::c_style | py::array::forcecast>& obs) {
  // The whole row: with observation memory, the stacked snapshots and actions (issue 27).
  const py::ssize_t d = static_cast<py::ssize_t>(p.input_dim());
  if (obs.ndim() != 2 || obs.shape(1) != d)
    throw py::value_error("Policy: obs must have shape (batch, " + std::to_string(d) + ")");
  py::array_t<double> out(obs.shape(0));
  double* dst = out.mutable_data();
  const float* src = obs.data();
  const std::size_t n = static_cast<std::size_t>(obs.shape(0));
  py::gil_scoped_release release;
  p.Query(src, n, dst);
  return out;
}

double BenchEnv(const std::string& config, int num_envs, double seconds, int threads,
                const py::dict& overrides) {
  const io::Config cfg = LoadConfig(config, overrides);
  py::gil_scoped_release release;
  return envs::BenchEnvStepsPerSecond(cfg.root(), num_envs, seconds, threads);
}

}  // namespace

void BindTools(py::module_& m) {
  m.def("analyze", &Analyze, py::arg("config"), py::arg("overrides") = py::dict(),
        py::arg("speed_step") = 1.0,
        "The controllability bound of `vsl analyze` as a dict (same keys and numbers; rows "
        "under 'meter_table' and 'severity'; 'text': the command's output).");
  m.def("plan", &Plan, py::arg("config"), py::arg("tse"), py::arg("policy") = py::none(),
        py::arg("controller") = "policy", py::arg("pings") = py::none(),
        py::arg("now") = py::none(), py::arg("overrides") = py::dict(), py::arg("out") = py::none(),
        py::arg("out_profile") = py::none(),
        "One plan of `vsl plan --tse`: 'json' (the CIRCLES speed_planner.json text), "
        "'records' (parsed), 'profile_csv', 'lanes' (stage arrays); out/out_profile also "
        "write the files as the command does.");
  m.def("evaluate", &Evaluate, py::arg("config"), py::arg("controller") = "none",
        py::arg("episodes") = 4, py::arg("seed") = 12345, py::arg("policy") = py::none(),
        py::arg("overrides") = py::dict(), py::arg("threads") = 0, py::arg("sweep_points") = 7,
        "Headless episodes of `vsl evaluate` (episode k seeded seed + k): one dict per "
        "controller run (sweep: one per constant).");
  m.def("bench_env", &BenchEnv, py::arg("config"), py::arg("num_envs") = 64,
        py::arg("seconds") = 5.0, py::arg("threads") = 0, py::arg("overrides") = py::dict(),
        "Env steps per second of `vsl bench env` (the C++ loop, no Python in it).");
  m.def(
      "write_demo_policy",
      [](const std::string& path, const std::vector<double>& obs_positions_m, double rho_b_min,
         double rho_b_max, std::optional<double> off_above) {
        planner::WriteSyntheticPolicy(path, obs_positions_m, rho_b_min, rho_b_max, off_above);
      },
      py::arg("path"), py::arg("obs_positions_m"), py::arg("rho_b_min"), py::arg("rho_b_max"),
      py::arg("off_above") = py::none(),
      "A synthetic TorchScript policy that honours the policy contract (smoke tests); "
      "off_above: its action range includes \"off\" above this rho_b (issue 26).");
  py::class_<planner::TorchPolicy, PolicyPtr>(
      m, "Policy", "A TorchScript policy exported by `vsl export`, checked against its contract.")
      .def(py::init([](const std::string& path) {
             planner::TorchPolicy::SetThreads(1);
             return PolicyPtr(planner::TorchPolicy::Load(path));
           }),
           py::arg("path"))
      .def("__call__", &QueryPolicy, py::arg("obs"), "rho_b (veh/m) for obs[batch, obs_dim]")
      .def_property_readonly("obs_positions_m", &planner::TorchPolicy::obs_positions_m)
      .def_property_readonly("obs_dim", &planner::TorchPolicy::input_dim)
      .def_property_readonly("obs_snapshots",
                             [](const planner::TorchPolicy& p) { return p.memory().snapshots; })
      .def_property_readonly("obs_actions",
                             [](const planner::TorchPolicy& p) { return p.memory().actions; })
      .def_property_readonly("rho_b_min", &planner::TorchPolicy::rho_b_min)
      .def_property_readonly("rho_b_max", &planner::TorchPolicy::rho_b_max)
      .def_property_readonly("format_version", &planner::TorchPolicy::format_version)
      .def_property_readonly("config", &planner::TorchPolicy::config)
      .def_property_readonly("created_by", &planner::TorchPolicy::created_by)
      .def_property_readonly("path", &planner::TorchPolicy::path)
      .def("__repr__", &planner::TorchPolicy::Describe);
}

}  // namespace vsl::python
