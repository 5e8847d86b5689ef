// The optimal (MPC) speed planner, the optimization-based benchmark of the RL planner
// (paper, sidebar "Optimal Planner", paragraphs "Estimated time of arrival (ETA)" and
// "Speed Planning"). Part of the torch-free control layer (src/control, + Ipopt): the
// pipeline (pipeline.h) runs it for the env, `vsl plan` and the microsim alike.
//
// What is planned. The plan is computed for a virtual vehicle that enters the corridor's
// upstream end s_0 = grid_x[0] at plan time (t_0 = 0; all times are relative to the plan
// time) with speed v_0 = clamp(vbar(s_0), v_min, v_max), and drives through the traffic
// state of the snapshot, frozen (the ETA's constant-state assumption). The target speed at
// position x is v^p at the time s^p reaches x. Input: the smoothed speed vbar at the
// planner grid points (the profile the RL planner designs on), linear in between.
//
// 1. ETA on the spatial grid S = [s_0, ..., s_l]: the planner grid points up to the horizon
//    end s_l = min(s_0 + horizon_m, grid_x[n-1]) (s_l is added when it falls inside a grid
//    interval). The paper writes t_i = t_{i-1} + int_{s_{i-1}}^{s_i} v(s) ds, which has units
//    m^2/s, not s; the arrival time integrates the slowness 1/v instead:
//        t_i = t_{i-1} + int_{s_{i-1}}^{s_i} ds / v(s).                         (ETA)
//    For v linear on [s_{i-1}, s_i] (knot speeds floored at eta_min_speed_mps, since 1/v
//    diverges at standstill) the integral is exact with the logarithmic mean:
//        int ds / v = (s_i - s_{i-1}) / u_i,  u_i = LogMean(v_{i-1}, v_i) = (b - a) / ln(b / a),
//    i.e. segment i is crossed at the constant speed u_i (the paper's constant state per
//    segment), and s_hat(t) is the linear interpolation of (t_i, s_i).
// 2. Time grid T^p, a refinement of T = [t_0, ..., t_l]: every t_i, plus ceil((t_i -
//    t_{i-1}) / time_step_s) - 1 equally spaced nodes inside [t_{i-1}, t_i]. Nodes t_0..t_M,
//    steps h_k = t_{k+1} - t_k <= time_step_s, s_hat_k = s_hat(t_k).
// 3. QP: the paper's optimal control problem (eq. ss, min int a^2, v_min <= v <= v_max,
//    0 <= s_hat - s <= d_max) discretised with a zero-order hold a_k on [t_k, t_{k+1}),
//    the exact discretisation of the double integrator:
//        s_{k+1} = s_k + h_k v_k + h_k^2 / 2 a_k,   v_{k+1} = v_k + h_k a_k,
//    objective sum_k h_k a_k^2 (= int a^2 dt exactly for piecewise-constant a),
//    v_min <= v_k <= v_max at the nodes (v is linear inside a step, so this holds for all t),
//    0 <= d_k = s_hat_k - s_k <= d_max at the nodes (between nodes s is quadratic and s_hat
//    linear; the constraint is enforced at the nodes only), d_0 = 0 and v_0 fixed.
//    Unknowns (d, v): the delay d instead of the position keeps the values O(d_max) and
//    makes the position constraints simple bounds; a is eliminated, a_k = (v_{k+1} - v_k)/h_k,
//    which turns the position update into the trapezoid and the objective into
//        sum_k (v_{k+1} - v_k)^2 / h_k,
//        d_{k+1} - d_k + h_k (v_k + v_{k+1}) / 2 = s_hat_{k+1} - s_hat_k
//    (M linear equalities; the same QP with fewer unknowns, which matters because the
//    sparse factorisation dominates the solve). Solved by Ipopt (interior point) with the
//    exact constant tridiagonal Hessian and the constant sparse Jacobian (4 non-zeros/row):
//    first with Mehrotra's predictor-corrector (fast on convex QPs, at most 50 iterations),
//    and only when that does not succeed again with Ipopt's default filter line search,
//    whose restoration phase detects infeasibility, which Mehrotra's method cannot.
// 4. Target speed by position: for x in [s_0, s^p_M] inside step k (s_k <= x <= s_{k+1}),
//        v^p(x) = sqrt(max(0, v_k^2 + 2 a_k (x - s_k)))    (constant-acceleration kinematics,
//    exact for the zero-order-hold plan); for x in (s^p_M, s_l] (the plan ends at most d_max
//    behind s_l) the last planned speed v_M; beyond the horizon s_l the smoothed profile vbar.
//
// Feasibility pre-check (before Ipopt, exact one-sided necessary conditions): with v_0
// fixed and a free, the farthest reachable node positions are those of v_k = v_max for all
// k >= 1, the nearest those of v_k = v_min. If the farthest falls more than d_max behind
// s_hat at some node, or the nearest gets ahead of s_hat, the QP is infeasible
// (kInfeasible, with the node and the offending key in the message; Ipopt is not called).
// Fallback: whenever the status is not kSolved/kAcceptable (infeasible, iteration limit,
// solver error, or a returned point that violates a constraint by more than the check
// tolerance) the target is the smoothed profile vbar itself and MpcReport::message says why.
//
// One MpcPlanner holds its Ipopt applications (options set once); it is not thread-safe.
// Solving in several threads at once, even with one planner each, is untested (the
// sequential MUMPS that Debian's Ipopt uses may keep global state).
// Cost: with Debian's Ipopt 3.11.9 + MUMPS the 15 km corridor at the default options (about
// 180 time steps, 16 iterations) takes about 30 ms per solve on one core, most of it fixed
// per-factorisation overhead of MUMPS rather than the size of the QP.
#ifndef VSL_SRC_CONTROL_MPC_PLANNER_H_
#define VSL_SRC_CONTROL_MPC_PLANNER_H_

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vsl::control {

// Config table [mpc] (configs/planner.toml documents every key).
struct MpcOptions {
  double d_max_m = 300.0;          // d_max > 0: largest delay behind the ETA trajectory
  double v_min_mps = 1.0;          // >= 0
  double v_max_mps = 35.0;         // > v_min_mps
  double horizon_m = 15000.0;      // L > 0, spatial horizon from the corridor start
  double time_step_s = 5.0;        // > 0, largest step of the refined time grid
  double eta_min_speed_mps = 1.0;  // > 0, floor of the ETA speeds (1/v diverges at 0)
  int max_iterations = 200;        // Ipopt max_iter per attempt, in [1, 100000]
  double tolerance = 1e-6;         // Ipopt tol and constr_viol_tol, in (0, 1)

  struct Violation {
    std::string key;   // field name, e.g. "d_max_m"
    std::string rule;  // e.g. "finite and > 0"
    double value = 0.0;
  };
  // The first invalid field (in declaration order), or nullopt.
  std::optional<Violation> FirstViolation() const;
  // Throws vsl::KeyError "<prefix>.<key>": "must be <rule>, got <value>".
  void Validate(const std::string& prefix = "mpc") const;
};

enum class MpcStatus {
  kSolved,         // Ipopt Solve_Succeeded, constraints checked: the plan is used
  kAcceptable,     // Ipopt Solved_To_Acceptable_Level, constraints checked: used
  kInfeasible,     // pre-check or Ipopt Infeasible_Problem_Detected: fallback
  kMaxIterations,  // Ipopt Maximum_Iterations_Exceeded (second attempt too): fallback
  kSolverError,    // any other Ipopt outcome, or a constraint violated at the result: fallback
};
const char* MpcStatusName(MpcStatus s);

struct MpcReport {
  MpcStatus status = MpcStatus::kSolverError;
  bool used() const { return status == MpcStatus::kSolved || status == MpcStatus::kAcceptable; }
  bool solver_called = false;
  std::string ipopt_status;    // Ipopt ApplicationReturnStatus name, "" when not called
  int iterations = 0;          // Ipopt iterations, both attempts together
  double objective = 0.0;      // sum_k h_k a_k^2 (m^2/s^3) at Ipopt's result
  double solve_ms = 0.0;       // wall time of the whole Plan call (ETA, QP, solve, target)
  std::size_t steps = 0;       // M, time steps of the refined grid
  double horizon_end_m = 0.0;  // s_l
  double horizon_s = 0.0;      // t_l, ETA of s_l relative to the plan time
  double max_delay_m = 0.0;    // max_k d_k of the result (0 when not solved)
  double max_violation = 0.0;  // largest bound / dynamics violation of the result
  std::string message;         // one line: the outcome, and why on fallback
};

// The refined QP trajectory (nodes k = 0..M; a has M entries, a_k on [t_k, t_{k+1})).
struct MpcTrajectory {
  std::vector<double> t_s, s_hat_m, s_m, v_mps, a_mps2;
};

// Logarithmic mean (b - a) / ln(b / a) of two positive speeds (a when a == b): the
// constant speed that crosses a segment with linear speed from a to b in the exact time
// int ds / v (ETA). Requires a, b > 0.
double LogMeanSpeed(double a, double b);

// Eq. (ETA) with constant speed u_i on each segment [s_{i-1}, s_i] (the paper's
// constant-state assumption, with the corrected integrand 1/v): t[0] = t0,
// t[i] = t[i-1] + (s[i] - s[i-1]) / u[i-1]. s has n entries (strictly increasing), u has
// n - 1 (> 0), t n. vsl::InputError on bad sizes or values.
void EstimateArrivalTimes(const double* s, const double* segment_speed, std::size_t n, double t0,
                          double* t);
// Eq. (ETA) for the speed linear between the knots (s_i, v_i), v floored at v_floor > 0:
// segment speeds LogMeanSpeed(max(v_{i-1}, v_floor), max(v_i, v_floor)). Returns t (n).
std::vector<double> EstimateArrivalTimesLinear(const double* s, const double* v, std::size_t n,
                                               double t0, double v_floor);

class MpcPlanner {
 public:
  // Validates opts (vsl::InputError naming mpc.<key>) and sets up the Ipopt application.
  explicit MpcPlanner(MpcOptions opts);
  ~MpcPlanner();
  MpcPlanner(const MpcPlanner&) = delete;
  MpcPlanner& operator=(const MpcPlanner&) = delete;

  // Plans on the grid grid_x[0..n) (strictly increasing, n >= 2) with the smoothed speeds
  // vbar[0..n) (finite, >= 0) and writes target[0..n) (caller-owned): the MPC target where
  // the status is kSolved/kAcceptable, vbar itself otherwise (fallback). Solver failures
  // are reported, not thrown; bad input throws vsl::InputError.
  MpcReport Plan(const double* grid_x, const double* vbar, std::size_t n, double* target);

  // The trajectory of the last Plan that called the solver (empty otherwise).
  const MpcTrajectory& trajectory() const { return traj_; }
  // The ETA grid of the last Plan: s_l points and their arrival times t_i.
  const std::vector<double>& eta_s_m() const { return eta_s_; }
  const std::vector<double>& eta_t_s() const { return eta_t_; }
  const MpcOptions& options() const { return opts_; }

 private:
  struct Solver;  // the Ipopt application (keeps Ipopt headers out of this header)
  MpcOptions opts_;
  std::unique_ptr<Solver> solver_;
  MpcTrajectory traj_;
  std::vector<double> eta_s_, eta_v_, eta_t_;
};

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_MPC_PLANNER_H_
