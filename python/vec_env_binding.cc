// vsl.VecEnv: the traffic env (envs/traffic_env.h) behind Gymnasium's VectorEnv API
// (gymnasium 0.29: reset(seed, options) -> (obs, info); step(actions) -> (obs, reward,
// terminated, truncated, info)), as EnvPool does it: the envs run in C++ on the env's own
// TBB arena, with the GIL released, and Python sees numpy arrays.
//
// Autoreset is same-step (envs/vec_env.h, Gymnasium 0.29's SyncVectorEnv convention): when
// env i ends an episode, obs[i] is already the first observation of its next episode, and
// info["final_observation"][i] (an object array, None elsewhere; mask
// info["_final_observation"]) holds the last observation of the finished one;
// info["final_info"][i] its info, with "episode": {"r": return, "l": length} as Gymnasium's
// RecordEpisodeStatistics writes it. Every other info entry is an array over envs (the
// fields of envs::EnvInfo) with its all-true mask "_<key>", Gymnasium's vector info layout.
//
// Arrays: by default step() returns new arrays (one copy of obs, reward, terminated and
// truncated per step); zero_copy=True returns read-only views of the env's own buffers,
// valid until the next step or reset. scripts/bench_python.py measures both.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "envs/traffic_env.h"
#include "python/bindings.h"

namespace py = pybind11;

namespace vsl::python {
namespace {

// The fallback space when gymnasium is not importable: what Box offers that RL code reads.
struct PlainBox {
  py::array low, high;
  py::tuple shape;
  py::object dtype;
};

py::array_t<float> Filled(const std::vector<py::ssize_t>& shape, double v) {
  py::array_t<float> a(shape);
  float* p = a.mutable_data();
  for (py::ssize_t k = 0; k < a.size(); ++k) p[k] = static_cast<float>(v);
  return a;
}

// gymnasium.spaces.Box(low, high, dtype=float32) when gymnasium imports, else vsl.Box.
py::object MakeBox(const std::vector<py::ssize_t>& shape, double low, double high) {
  py::array_t<float> lo = Filled(shape, low), hi = Filled(shape, high);
  py::object float32 = py::module_::import("numpy").attr("float32");
  try {
    py::object box = py::module_::import("gymnasium.spaces").attr("Box");
    return box(lo, hi, py::arg("dtype") = float32);
  } catch (const py::error_already_set& e) {
    if (!e.matches(PyExc_ImportError)) throw;
  }
  py::tuple t(shape.size());
  for (size_t k = 0; k < shape.size(); ++k) t[k] = shape[k];
  return py::cast(PlainBox{lo, hi, t, float32});
}

class PyVecEnv {
 public:
  PyVecEnv(const std::string& config, int num_envs, uint64_t seed, const py::dict& overrides,
           int threads, bool zero_copy)
      : seed_(seed), zero_copy_(zero_copy) {
    env_ =
        std::make_unique<envs::TrafficVecEnv>(LoadEnvConfig(config, overrides), num_envs, threads);
    const envs::EnvSpec& s = env_->spec();
    const py::ssize_t n = num_envs, d = s.obs_dim;
    // Speeds (m/s) of a noisy, smoothed TSE: no bound the space could promise.
    single_obs_space_ = MakeBox({d}, -INFINITY, INFINITY);
    single_act_space_ = MakeBox({1}, s.action_low, s.action_high);
    obs_space_ = MakeBox({n, d}, -INFINITY, INFINITY);
    act_space_ = MakeBox({n, 1}, s.action_low, s.action_high);
    actions_.resize(num_envs);
  }

  int num_envs() const { return env_->num_envs(); }
  const envs::EnvSpec& spec() const { return env_->spec(); }

  py::tuple Reset(std::optional<py::object> seed, const py::object& /*options*/) {
    // seed=None: the constructor's seed on the first reset, then the next block of
    // num_envs seeds, so every reset of one VecEnv draws new, reproducible episodes.
    uint64_t s = next_seed_ ? *next_seed_ : seed_;
    if (seed && !seed->is_none()) s = seed->cast<uint64_t>();
    next_seed_ = s + static_cast<uint64_t>(num_envs());
    std::unique_lock<std::mutex> lock(mu_, std::defer_lock);
    {
      py::gil_scoped_release release;
      lock.lock();
      env_->Reset(s, &reset_obs_);
    }
    return py::make_tuple(Array2d(reset_obs_.data()), py::dict());
  }

  py::tuple Step(const py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
    const int n = num_envs();
    if (a.size() != n || (a.ndim() == 2 && a.shape(1) != 1) || a.ndim() > 2) {
      std::string got;
      for (py::ssize_t k = 0; k < a.ndim(); ++k) got += std::to_string(a.shape(k)) + ",";
      throw py::value_error("VecEnv.step: actions must have shape (" + std::to_string(n) +
                            ",) or (" + std::to_string(n) + ", 1), got (" + got + ")");
    }
    std::copy(a.data(), a.data() + n, actions_.begin());
    // The lock keeps a second Python thread's step off these buffers until the arrays of
    // this one are built; it is taken without the GIL, so the two cannot deadlock.
    std::unique_lock<std::mutex> lock(mu_, std::defer_lock);
    {
      py::gil_scoped_release release;
      lock.lock();
      env_->Step(actions_, &out_);
    }
    const envs::StepResult& r = out_;
    py::array obs = Array2d(r.obs.data());
    py::array reward = View(r.reward.data(), {n}, py::dtype::of<float>());
    py::array term = View(r.terminated.data(), {n}, py::dtype("bool"));
    py::array trunc = View(r.truncated.data(), {n}, py::dtype("bool"));
    return py::make_tuple(obs, reward, term, trunc, Info());
  }

  py::object single_observation_space() const { return single_obs_space_; }
  py::object single_action_space() const { return single_act_space_; }
  py::object observation_space() const { return obs_space_; }
  py::object action_space() const { return act_space_; }

 private:
  // A view of env-owned floats (zero_copy) or a copy of them; views are read-only, since a
  // write would change the env's next input.
  py::array View(const void* p, const std::vector<py::ssize_t>& shape, const py::dtype& dt) {
    py::array view(dt, shape, p, py::cast(this, py::return_value_policy::reference));
    if (zero_copy_) {
      view.attr("setflags")(py::arg("write") = false);
      return view;
    }
    return py::array::ensure(view.attr("copy")());
  }
  py::array Array2d(const float* p) {
    return View(p, {num_envs(), spec().obs_dim}, py::dtype::of<float>());
  }

  py::dict Info() const {
    const int n = num_envs(), d = spec().obs_dim;
    const envs::StepResult& r = out_;
    py::dict info;
    py::array_t<bool> all_true(n);
    for (int i = 0; i < n; ++i) all_true.mutable_data()[i] = true;
    auto field = [&](const char* key, auto get) {
      using T = decltype(get(r.info[0]));
      py::array_t<T> a(n);
      for (int i = 0; i < n; ++i) a.mutable_data()[i] = get(r.info[i]);
      info[key] = a;
      info[(std::string("_") + key).c_str()] = all_true;
    };
    using E = envs::EnvInfo;
    static const std::pair<const char*, double E::*> kNumbers[] = {
        {"throughput_veh_per_h", &E::throughput_veh_per_h},
        {"mean_speed_mps", &E::mean_speed_mps},
        {"speed_std_mps", &E::speed_std_mps},
        {"travel_time_veh_h", &E::travel_time_veh_h},
        {"distance_veh_km", &E::distance_veh_km},
        {"queue_veh", &E::queue_veh},
        {"rho_b", &E::rho_b},
        {"episode_return", &E::episode_return},
        {"x_bn_m", &E::x_bn_m},
        {"buffer_length_m", &E::buffer_length_m},
        {"buffer_speed_mps", &E::buffer_speed_mps}};
    for (const auto& [key, member] : kNumbers)
      field(key, [m = member](const E& e) { return e.*m; });
    field("episode_step", [](const E& e) { return e.episode_step; });
    field("bottleneck_found", [](const E& e) { return e.bottleneck_found; });
    field("guard_open", [](const E& e) { return e.guard_open; });
    bool any_done = false;
    for (int i = 0; i < n; ++i) any_done |= r.terminated[i] || r.truncated[i];
    if (!any_done) return info;
    // Gymnasium 0.29 adds these keys only on steps where some env finished.
    // np.empty of objects holds None everywhere (a raw object array would hold NULLs).
    py::object empty = py::module_::import("numpy").attr("empty");
    py::object final_obs = empty(n, py::arg("dtype") = "O");
    py::object final_info = empty(n, py::arg("dtype") = "O");
    py::array_t<bool> mask(n);
    const py::list fields = py::list(info.attr("keys")());
    for (int i = 0; i < n; ++i) {
      const bool done = r.terminated[i] || r.truncated[i];
      mask.mutable_data()[i] = done;
      py::object o = py::none(), fi = py::none();
      if (done) {
        py::array_t<float> row(d);
        std::copy(r.final_obs.begin() + static_cast<size_t>(i) * d,
                  r.final_obs.begin() + static_cast<size_t>(i + 1) * d, row.mutable_data());
        o = row;
        py::dict di;
        for (const py::handle k : fields) {
          const std::string key = py::str(k);
          if (key[0] != '_') di[k] = info[k].attr("__getitem__")(i);
        }
        py::dict episode;
        episode["r"] = r.info[i].episode_return;
        episode["l"] = r.info[i].episode_step;
        di["episode"] = episode;
        fi = di;
      }
      // Object arrays hold references: set through the API, not through raw pointers.
      final_obs.attr("__setitem__")(i, o);
      final_info.attr("__setitem__")(i, fi);
    }
    info["final_observation"] = final_obs;
    info["_final_observation"] = mask;
    info["final_info"] = final_info;
    info["_final_info"] = mask;
    return info;
  }

  std::unique_ptr<envs::TrafficVecEnv> env_;
  uint64_t seed_;
  std::optional<uint64_t> next_seed_;
  bool zero_copy_;
  std::mutex mu_;
  std::vector<float> actions_, reset_obs_;
  envs::StepResult out_;
  py::object single_obs_space_, single_act_space_, obs_space_, act_space_;
};

}  // namespace

void BindVecEnv(py::module_& m) {
  py::class_<PlainBox>(m, "Box",
                       "The space of VecEnv when gymnasium is not importable: low, high, shape, "
                       "dtype (float32), as gymnasium.spaces.Box has them.")
      .def_readonly("low", &PlainBox::low)
      .def_readonly("high", &PlainBox::high)
      .def_readonly("shape", &PlainBox::shape)
      .def_readonly("dtype", &PlainBox::dtype)
      .def(
          "contains",
          [](const PlainBox& b, const py::object& x) {
            py::module_ np = py::module_::import("numpy");
            py::object a = np.attr("asarray")(x, b.dtype);
            if (!py::object(a.attr("shape")).equal(b.shape)) return false;
            return np
                .attr("all")(np.attr("logical_and")(np.attr("greater_equal")(a, b.low),
                                                    np.attr("less_equal")(a, b.high)))
                .cast<bool>();
          },
          py::arg("x"))
      .def(
          "sample",
          [](const PlainBox& b, const py::object& seed) {
            // Uniform where both bounds are finite, standard normal where not (as Box).
            py::module_ np = py::module_::import("numpy");
            py::object rng = np.attr("random").attr("default_rng")(seed);
            py::object finite =
                np.attr("logical_and")(np.attr("isfinite")(b.low), np.attr("isfinite")(b.high));
            py::object lo = np.attr("where")(finite, b.low, 0.0);
            py::object hi = np.attr("where")(finite, b.high, 1.0);
            py::object u = rng.attr("uniform")(lo, hi);
            py::object z = rng.attr("standard_normal")(b.shape);
            return np.attr("where")(finite, u, z).attr("astype")(b.dtype);
          },
          py::arg("seed") = py::none())
      .def("__repr__", [](const PlainBox& b) {
        return "Box(" + py::repr(b.shape).cast<std::string>() + ", float32)";
      });

  py::class_<PyVecEnv>(m, "VecEnv", R"doc(
The traffic env of a config as a Gymnasium VectorEnv (0.29 API, same-step autoreset).

VecEnv(config, num_envs, seed=0, overrides={}, threads=0, zero_copy=False)
  config: a TOML env config (configs/default.toml); overrides: {"dotted.key": value}, as
  `--set`; threads: 0 = all cores (results do not depend on it); zero_copy: step/reset
  return read-only views of the env's buffers, valid until the next step.
reset(seed=None, options=None) -> (obs, info): env i is seeded seed + i.
step(actions) -> (obs, reward, terminated, truncated, info); actions: rho_b (veh/m) per
  env, shape (num_envs,) or (num_envs, 1), clipped to the action space.)doc")
      .def(py::init<const std::string&, int, uint64_t, const py::dict&, int, bool>(),
           py::arg("config"), py::arg("num_envs"), py::arg("seed") = 0,
           py::arg("overrides") = py::dict(), py::arg("threads") = 0, py::arg("zero_copy") = false)
      .def("reset", &PyVecEnv::Reset, py::arg("seed") = py::none(), py::arg("options") = py::none())
      .def("step", &PyVecEnv::Step, py::arg("actions"))
      .def("close", [](PyVecEnv&) {})
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PyVecEnv&, py::args) { return false; })
      .def_property_readonly("num_envs", &PyVecEnv::num_envs)
      .def_property_readonly("single_observation_space", &PyVecEnv::single_observation_space)
      .def_property_readonly("single_action_space", &PyVecEnv::single_action_space)
      .def_property_readonly("observation_space", &PyVecEnv::observation_space)
      .def_property_readonly("action_space", &PyVecEnv::action_space)
      .def_property_readonly("obs_positions_m",
                             [](const PyVecEnv& e) { return e.spec().obs_positions_m; })
      // The row's layout: obs_dim = obs_snapshots * obs_row + obs_actions (issue 27).
      .def_property_readonly("obs_row",
                             [](const PyVecEnv& e) {
                               const envs::EnvSpec& s = e.spec();
                               return (s.obs_dim - s.obs_actions) / s.obs_snapshots;
                             })
      .def_property_readonly("obs_snapshots",
                             [](const PyVecEnv& e) { return e.spec().obs_snapshots; })
      .def_property_readonly("obs_actions", [](const PyVecEnv& e) { return e.spec().obs_actions; })
      .def_property_readonly("max_episode_steps",
                             [](const PyVecEnv& e) { return e.spec().max_episode_steps; })
      .def_property_readonly("control_interval_s",
                             [](const PyVecEnv& e) { return e.spec().control_interval_s; })
      .def_property_readonly("reward_scale",
                             [](const PyVecEnv& e) { return e.spec().reward_scale; })
      .def_property_readonly_static("metadata",
                                    [](py::object) {
                                      py::dict d;
                                      d["autoreset_mode"] = "SameStep";
                                      d["render_modes"] = py::list();
                                      return d;
                                    })
      .def_property_readonly("render_mode", [](const PyVecEnv&) { return py::none(); })
      .def_property_readonly("unwrapped", [](py::object self) { return self; });
}

}  // namespace vsl::python
