// `vsl bench env` measurement (env_bench.h).
#include "envs/env_bench.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "envs/env_factory.h"
#include "src/model/isa.h"
#include "src/model/step_kernels.h"

namespace vsl::envs {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

EnvBenchResult BenchEnv(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                        int threads) {
  if (num_envs < 1) throw std::invalid_argument("bench env: --envs must be >= 1");
  if (!(seconds >= 0.0)) throw std::invalid_argument("bench env: --seconds must be >= 0");
  const EnvConfig cfg = ParseEnvConfig(root);
  std::unique_ptr<VecEnv> env = MakeVecEnv(root, num_envs, threads);
  const EnvSpec& spec = env->spec();
  EnvBenchResult res;

  // The solver work of one env step: the CFL step cfl dx / max gamma (time_stepper.h; an
  // AV never shortens it, its V is at most its cell's gamma), each substep landing exactly.
  const model::RoadSpec& road = cfg.road;
  res.cells = road.cells;
  const double dx = road.length_m / road.cells;
  double gamma_max = road.speed_limit_mps;
  for (const model::ZoneSpec& z : road.zones) gamma_max = std::max(gamma_max, z.speed_limit_mps);
  const double dt = cfg.control.cfl * dx / gamma_max;
  const double sub = cfg.control.substep_s;
  const int per_substep = static_cast<int>(std::ceil(sub / dt * (1.0 - 1e-12)));
  res.solver_steps_per_env_step = cfg.SubstepsPerInterval() * per_substep;
  const model::Isa bare_isa = model::BestIsa();
  res.bare_isa = model::IsaName(bare_isa);
  const auto bare_step = model::KernelsFor(bare_isa).bare_godunov_step;
  const double rho_max = road.rho_max_veh_per_m;
  std::vector<std::vector<double>> rho(num_envs, std::vector<double>(road.cells, 0.3 * rho_max));
  // The bare loop's scratch, per env, allocated once, so that its rate does not include
  // the allocator (nor the substep count's recomputation).
  const int substeps = cfg.SubstepsPerInterval();
  std::vector<std::vector<double>> bare_flux(num_envs, std::vector<double>(road.cells + 1)),
      bare_dem(num_envs, std::vector<double>(road.cells)),
      bare_sup(num_envs, std::vector<double>(road.cells));
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  int64_t bare_env_steps = 0;
  // One env step of bare solver work for every env (one road per task, as the env's).
  auto bare_round = [&] {
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, num_envs, 1),
                        [&](const tbb::blocked_range<int>& r) {
                          for (int i = r.begin(); i < r.end(); ++i) {
                            std::vector<double>& flux = bare_flux[i];
                            std::vector<double>& dem = bare_dem[i];
                            std::vector<double>& sup = bare_sup[i];
                            for (int s = 0; s < substeps; ++s) {
                              double t = 0.0;
                              for (int k = 0; k < per_substep; ++k) {
                                const double h = std::min(dt, sub - t);
                                bare_step(rho[i].data(), dem.data(), sup.data(), flux.data(),
                                          road.cells, gamma_max, rho_max, h / dx);
                                t += h;
                              }
                            }
                          }
                        });
    });
    bare_env_steps += num_envs;
  };

  std::vector<float> obs;
  env->Reset(0, &obs);
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<float> act(static_cast<float>(spec.action_low),
                                            static_cast<float>(spec.action_high));
  std::vector<float> actions(num_envs);
  StepResult out;
  int64_t steps = 0;
  // Rounds of env steps and of the bare solver alternate, so that both see the same
  // machine (other load, clock changes): the ratio is taken side by side.
  do {
    const double round = std::min(0.5, std::max(0.0, seconds - res.wall_s));
    const auto t0 = Clock::now();
    double el = 0.0;
    do {
      for (float& a : actions) a = act(rng);
      env->Step(actions, &out);
      ++steps;
      el = Since(t0);
    } while (el < round);
    res.wall_s += el;
    const auto b0 = Clock::now();
    double bel = 0.0;
    do {
      bare_round();
      bel = Since(b0);
    } while (bel < 0.2 * el);
    res.bare_wall_s += bel;
  } while (res.wall_s < seconds);
  res.env_steps = steps * num_envs;
  res.env_steps_per_s = static_cast<double>(res.env_steps) / res.wall_s;
  res.bare_env_steps_per_s = static_cast<double>(bare_env_steps) / res.bare_wall_s;
  return res;
}

double BenchEnvStepsPerSecond(const vsl::io::ConfigTable& root, int num_envs, double seconds,
                              int threads) {
  return BenchEnv(root, num_envs, seconds, threads).env_steps_per_s;
}

}  // namespace vsl::envs
