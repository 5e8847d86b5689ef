#include "src/control/mpc_planner.h"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

// Ipopt treats |bound| >= 1e19 as "no bound" (nlp_{lower,upper}_bound_inf).
constexpr double kNoBound = 1e20;

std::string Fmt(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

const char* IpoptStatusName(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level:
      return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected:
      return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates:
      return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop:
      return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found:
      return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed:
      return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation:
      return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded:
      return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition:
      return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option:
      return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected:
      return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception:
      return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown:
      return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory:
      return "Insufficient_Memory";
    case Ipopt::Internal_Error:
      return "Internal_Error";
  }
  return "unknown";
}

// The discretised QP of the header, step 3, in Ipopt's TNLP form, with the acceleration
// eliminated: a_k = (v_{k+1} - v_k) / h_k (eq. ss, zero-order hold), so the position
// update s_{k+1} = s_k + h_k v_k + h_k^2 / 2 a_k becomes the trapezoid
// s_{k+1} = s_k + h_k (v_k + v_{k+1}) / 2 and the objective sum_k h_k a_k^2 becomes
// sum_k (v_{k+1} - v_k)^2 / h_k. Same QP, a third fewer unknowns and half the equalities,
// which matters because the sparse factorisation dominates the solve time.
// Unknowns, in order: d_0..d_M (delay s_hat_k - s_k, m), v_0..v_M (m/s).
// Constraint k: d_{k+1} - d_k + h_k (v_k + v_{k+1}) / 2 = s_hat_{k+1} - s_hat_k.
struct QpData {
  std::vector<double> h;       // step lengths h_k (M)
  std::vector<double> ds_hat;  // s_hat_{k+1} - s_hat_k (M)
  double d_max = 0.0, v_min = 0.0, v_max = 0.0, v0 = 0.0;
  std::vector<double> x_start;  // starting point (2M + 2)
  // Result.
  std::vector<double> x;
  double objective = 0.0;
};

class QpTnlp : public Ipopt::TNLP {
 public:
  explicit QpTnlp(QpData* q) : q_(q), m_(static_cast<Ipopt::Index>(q->h.size())) {}

  Ipopt::Index D(Ipopt::Index k) const { return k; }
  Ipopt::Index V(Ipopt::Index k) const { return m_ + 1 + k; }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g,
                    Ipopt::Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = 2 * m_ + 2;
    m = m_;
    nnz_jac_g = 4 * m_;      // d_{k+1}, d_k, v_k, v_{k+1}
    nnz_h_lag = 2 * m_ + 1;  // tridiagonal in v (lower triangle)
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index,
                       Ipopt::Number* g_l, Ipopt::Number* g_u) override {
    for (Ipopt::Index k = 0; k <= m_; ++k) {
      // 0 <= s_hat - s <= d_max; the virtual vehicle starts on the ETA: d_0 = 0.
      x_l[D(k)] = 0.0;
      x_u[D(k)] = k == 0 ? 0.0 : q_->d_max;
      x_l[V(k)] = k == 0 ? q_->v0 : q_->v_min;
      x_u[V(k)] = k == 0 ? q_->v0 : q_->v_max;
    }
    for (Ipopt::Index k = 0; k < m_; ++k) g_l[k] = g_u[k] = q_->ds_hat[k];
    return true;
  }

  bool get_constraints_linearity(Ipopt::Index m, LinearityType* t) override {
    for (Ipopt::Index i = 0; i < m; ++i) t[i] = LINEAR;
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z,
                          Ipopt::Number*, Ipopt::Number*, Ipopt::Index, bool init_lambda,
                          Ipopt::Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    std::copy(q_->x_start.begin(), q_->x_start.begin() + n, x);
    return true;
  }

  // Objective sum_k h_k a_k^2 = sum_k (v_{k+1} - v_k)^2 / h_k (= int a^2 dt, zero-order hold).
  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& f) override {
    double s = 0.0;
    for (Ipopt::Index k = 0; k < m_; ++k) {
      const double dv = x[V(k + 1)] - x[V(k)];
      s += dv * dv / q_->h[k];
    }
    f = s;
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* g) override {
    std::fill(g, g + n, 0.0);
    for (Ipopt::Index k = 0; k < m_; ++k) {
      const double r = 2.0 * (x[V(k + 1)] - x[V(k)]) / q_->h[k];
      g[V(k + 1)] += r;
      g[V(k)] -= r;
    }
    return true;
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index, Ipopt::Number* g) override {
    for (Ipopt::Index k = 0; k < m_; ++k)
      g[k] = x[D(k + 1)] - x[D(k)] + 0.5 * q_->h[k] * (x[V(k)] + x[V(k + 1)]);
    return true;
  }

  bool eval_jac_g(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index,
                  Ipopt::Index* row, Ipopt::Index* col, Ipopt::Number* val) override {
    for (Ipopt::Index k = 0; k < m_; ++k) {
      const Ipopt::Index e = 4 * k;
      if (val == nullptr) {
        const Ipopt::Index cols[4] = {D(k + 1), D(k), V(k), V(k + 1)};
        for (int j = 0; j < 4; ++j) {
          row[e + j] = k;
          col[e + j] = cols[j];
        }
      } else {
        const double hh = 0.5 * q_->h[k];
        val[e] = 1.0;
        val[e + 1] = -1.0;
        val[e + 2] = hh;
        val[e + 3] = hh;
      }
    }
    return true;
  }

  // Hessian of the Lagrangian: the constraints are linear, so obj_factor times the
  // tridiagonal Hessian of sum (v_{k+1} - v_k)^2 / h_k: diagonal 2/h_{k-1} + 2/h_k,
  // off-diagonal -2/h_k. Entries 0..M the diagonal of v_0..v_M, M+1.. the (k+1, k) ones.
  bool eval_h(Ipopt::Index, const Ipopt::Number*, bool, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index* row, Ipopt::Index* col,
              Ipopt::Number* val) override {
    if (val == nullptr) {
      for (Ipopt::Index k = 0; k <= m_; ++k) row[k] = col[k] = V(k);
      for (Ipopt::Index k = 0; k < m_; ++k) {
        row[m_ + 1 + k] = V(k + 1);
        col[m_ + 1 + k] = V(k);
      }
      return true;
    }
    for (Ipopt::Index k = 0; k <= m_; ++k) val[k] = 0.0;
    for (Ipopt::Index k = 0; k < m_; ++k) {
      const double c = obj_factor * 2.0 / q_->h[k];
      val[k] += c;
      val[k + 1] += c;
      val[m_ + 1 + k] = -c;
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Index,
                         const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    q_->x.assign(x, x + n);
    q_->objective = obj_value;
  }

 private:
  QpData* q_;
  Ipopt::Index m_;
};

void CheckGrid(const double* x, std::size_t n, const char* what) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]))
      throw InputError(std::string("mpc: ") + what + "[" + std::to_string(i) + "] is not finite");
    if (i > 0 && !(x[i] > x[i - 1]))
      throw InputError(std::string("mpc: ") + what + " must increase strictly, got " +
                       FormatValue(x[i - 1]) + " then " + FormatValue(x[i]));
  }
}

}  // namespace

std::optional<MpcOptions::Violation> MpcOptions::FirstViolation() const {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(d_max_m)) return Violation{"d_max_m", "finite and > 0", d_max_m};
  if (!(std::isfinite(v_min_mps) && v_min_mps >= 0.0))
    return Violation{"v_min_mps", "finite and >= 0", v_min_mps};
  if (!(std::isfinite(v_max_mps) && v_max_mps > v_min_mps))
    return Violation{"v_max_mps", "finite and > v_min_mps = " + FormatValue(v_min_mps), v_max_mps};
  if (!pos(horizon_m)) return Violation{"horizon_m", "finite and > 0", horizon_m};
  if (!pos(time_step_s)) return Violation{"time_step_s", "finite and > 0", time_step_s};
  if (!pos(eta_min_speed_mps))
    return Violation{"eta_min_speed_mps", "finite and > 0", eta_min_speed_mps};
  if (max_iterations < 1 || max_iterations > 100000)
    return Violation{"max_iterations", "an integer in [1, 100000]",
                     static_cast<double>(max_iterations)};
  if (!(std::isfinite(tolerance) && tolerance > 0.0 && tolerance < 1.0))
    return Violation{"tolerance", "finite and in (0, 1)", tolerance};
  return std::nullopt;
}

void MpcOptions::Validate(const std::string& prefix) const {
  if (auto v = FirstViolation())
    throw KeyError(prefix + "." + v->key, "must be " + v->rule + ", got " + FormatValue(v->value));
}

const char* MpcStatusName(MpcStatus s) {
  switch (s) {
    case MpcStatus::kSolved:
      return "solved";
    case MpcStatus::kAcceptable:
      return "acceptable";
    case MpcStatus::kInfeasible:
      return "infeasible";
    case MpcStatus::kMaxIterations:
      return "max_iterations";
    case MpcStatus::kSolverError:
      return "solver_error";
  }
  return "unknown";
}

double LogMeanSpeed(double a, double b) {
  // L(a, b) = (b - a) / ln(b / a) = a r / log1p(r), r = b / a - 1; the series
  // a (1 + r/2 - r^2/12) avoids 0/0 when a and b (almost) coincide.
  const double r = b / a - 1.0;
  if (std::fabs(r) < 1e-6) return a * (1.0 + r / 2.0 - r * r / 12.0);
  return a * r / std::log1p(r);
}

void EstimateArrivalTimes(const double* s, const double* u, std::size_t n, double t0, double* t) {
  if (n < 1) throw InputError("mpc: ETA needs at least one grid point");
  if (!std::isfinite(t0)) throw InputError("mpc: ETA start time is not finite");
  CheckGrid(s, n, "ETA grid");
  t[0] = t0;
  for (std::size_t i = 1; i < n; ++i) {
    if (!(std::isfinite(u[i - 1]) && u[i - 1] > 0.0))
      throw InputError("mpc: ETA segment speed " + std::to_string(i - 1) + " must be > 0, got " +
                       FormatValue(u[i - 1]));
    // Eq. (ETA) with the paper's integrand v corrected to 1/v (see the header): the time
    // to cross a segment at constant speed u is its length over u, not its length times u.
    t[i] = t[i - 1] + (s[i] - s[i - 1]) / u[i - 1];
  }
}

std::vector<double> EstimateArrivalTimesLinear(const double* s, const double* v, std::size_t n,
                                               double t0, double v_floor) {
  if (!(std::isfinite(v_floor) && v_floor > 0.0))
    throw InputError("mpc: ETA speed floor must be > 0, got " + FormatValue(v_floor));
  std::vector<double> u(n > 0 ? n - 1 : 0), t(n);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (!std::isfinite(v[i]) || !std::isfinite(v[i + 1]))
      throw InputError("mpc: ETA speed " + std::to_string(i) + " is not finite");
    u[i] = LogMeanSpeed(std::max(v[i], v_floor), std::max(v[i + 1], v_floor));
  }
  EstimateArrivalTimes(s, u.data(), n, t0, t.data());
  return t;
}

// Two Ipopt applications, options set once. `fast` uses Mehrotra's predictor-corrector,
// Ipopt's recommended mode for convex QPs (about half the iterations of the default), but
// it has no globalisation: on an infeasible QP it iterates until its limit instead of
// reporting it. So it gets kMehrotraMaxIterations, and when it does not succeed the QP is
// solved again by `robust`, Ipopt's default filter line search, whose restoration phase
// proves infeasibility (Infeasible_Problem_Detected), with mpc.max_iterations.
struct MpcPlanner::Solver {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> fast, robust;
};

namespace {

// Mehrotra converges in 12-25 iterations on every feasible corridor case we tried; far
// beyond that the QP is almost always infeasible.
constexpr int kMehrotraMaxIterations = 50;
// Largest refined time grid Plan accepts: far beyond any corridor (15 km at the 1 m/s ETA
// floor in 1 s steps is 15000), but a typo like time_step_s = 1e-6 must not exhaust memory.
constexpr long kMaxSteps = 1000000;

Ipopt::SmartPtr<Ipopt::IpoptApplication> MakeIpopt(const MpcOptions& m, bool mehrotra,
                                                   int max_iterations) {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  Ipopt::SmartPtr<Ipopt::OptionsList> o = app->Options();
  bool ok = true;
  ok &= o->SetIntegerValue("print_level", 0);
  ok &= o->SetStringValue("sb", "yes");  // no banner
  // A QP: the Hessian and both Jacobians are constant, evaluate them once.
  ok &= o->SetStringValue("hessian_constant", "yes");
  ok &= o->SetStringValue("jac_c_constant", "yes");
  ok &= o->SetStringValue("jac_d_constant", "yes");
  ok &= o->SetStringValue("mehrotra_algorithm", mehrotra ? "yes" : "no");
  ok &= o->SetIntegerValue("max_iter", max_iterations);
  ok &= o->SetNumericValue("tol", m.tolerance);
  ok &= o->SetNumericValue("constr_viol_tol", m.tolerance);
  ok &= o->SetNumericValue("acceptable_constr_viol_tol", 100.0 * m.tolerance);
  // The objective (m^2/s^3) is O(1e-2..10) and nearly flat near a smooth optimum; scaled
  // by 100 the dual tolerance resolves it (a constant-speed ETA then ends within ~0.2 m of
  // s_hat instead of ~1.4 m) at no extra iterations.
  ok &= o->SetNumericValue("obj_scaling_factor", 100.0);
  if (!ok) throw std::runtime_error("mpc: Ipopt rejected an option");
  // Initialize from an empty stream: never read an ipopt.opt from the working directory.
  std::istringstream none;
  if (app->Initialize(none) != Ipopt::Solve_Succeeded)
    throw std::runtime_error("mpc: Ipopt initialization failed");
  return app;
}

// Why Plan falls back to the smoothed profile: the status and the message's reason.
struct Failure {
  MpcStatus status;
  std::string why;
};

// The refined time grid T^p of the header, step 2: nodes t_0..t_M and s_hat_k = s_hat(t_k).
struct TimeGrid {
  std::vector<double> t, s_hat;
};

// Plan's input contract: n >= 2, grid_x strictly increasing, vbar finite and >= 0.
void CheckPlanInput(const double* grid_x, const double* vbar, std::size_t n) {
  if (n < 2) throw InputError("mpc: the grid needs at least 2 points, got " + std::to_string(n));
  CheckGrid(grid_x, n, "grid");
  for (std::size_t i = 0; i < n; ++i)
    if (!(std::isfinite(vbar[i]) && vbar[i] >= 0.0))
      throw InputError("mpc: smoothed speed " + std::to_string(i) +
                       " must be finite and >= 0, got " + FormatValue(vbar[i]));
}

// How close a grid point must be to the horizon end s_l to count as s_l (steps 1 and 4).
double HorizonSnap(double s_l) { return 1e-9 * std::max(1.0, std::fabs(s_l)); }

// Step 1 (header): the ETA grid S = [s_0, ..., s_l] (the grid points before the horizon
// end s_l = min(s_0 + horizon_m, grid_x[n-1]), then s_l itself with the speed linear
// between grid points) and its arrival times, eq. (ETA). Returns s_l.
double BuildEtaGrid(const double* grid_x, const double* vbar, std::size_t n, const MpcOptions& o,
                    std::vector<double>* eta_s, std::vector<double>* eta_v,
                    std::vector<double>* eta_t) {
  const double s0 = grid_x[0];
  const double s_l = std::min(s0 + o.horizon_m, grid_x[n - 1]);
  const double snap = HorizonSnap(s_l);
  eta_s->clear();
  eta_v->clear();
  std::size_t j = 0;
  for (; j < n && grid_x[j] < s_l - snap; ++j) {
    eta_s->push_back(grid_x[j]);
    eta_v->push_back(vbar[j]);
  }
  double v_l = vbar[n - 1];
  if (j < n) {
    if (grid_x[j] <= s_l + snap || j == 0) {
      v_l = vbar[j];
    } else {  // s_l inside [grid_x[j-1], grid_x[j]]: the speed is linear there
      const double w = (s_l - grid_x[j - 1]) / (grid_x[j] - grid_x[j - 1]);
      v_l = vbar[j - 1] + w * (vbar[j] - vbar[j - 1]);
    }
  }
  eta_s->push_back(s_l);
  eta_v->push_back(v_l);
  *eta_t = EstimateArrivalTimesLinear(eta_s->data(), eta_v->data(), eta_s->size(), 0.0,
                                      o.eta_min_speed_mps);
  return s_l;
}

// Step 2 (header): the refined time grid T^p and s_hat at its nodes (s_hat is linear in t on
// each ETA segment, the constant speed u_i). Fails on an empty horizon or a grid too fine
// to allocate (e.g. time_step_s = 1e-6).
std::optional<Failure> RefineTimeGrid(const std::vector<double>& eta_s,
                                      const std::vector<double>& eta_t, double time_step_s,
                                      TimeGrid* grid) {
  if (eta_s.size() < 2) return Failure{MpcStatus::kSolverError, "empty horizon"};
  if (eta_t.back() / time_step_s > kMaxSteps)
    return Failure{MpcStatus::kSolverError,
                   "the ETA horizon of " + Fmt("%.1f", eta_t.back()) + " s needs more than " +
                       std::to_string(kMaxSteps) +
                       " steps of mpc.time_step_s = " + FormatValue(time_step_s)};
  std::vector<double>& t_node = grid->t;
  std::vector<double>& s_hat = grid->s_hat;
  t_node.assign(1, 0.0);
  s_hat.assign(1, eta_s[0]);
  for (std::size_t i = 1; i < eta_s.size(); ++i) {
    const double dt = eta_t[i] - eta_t[i - 1];
    const double ds = eta_s[i] - eta_s[i - 1];
    const int parts = std::max(1, static_cast<int>(std::ceil(dt / time_step_s - 1e-9)));
    for (int p = 1; p <= parts; ++p) {
      const double w = static_cast<double>(p) / parts;
      t_node.push_back(p == parts ? eta_t[i] : eta_t[i - 1] + w * dt);
      s_hat.push_back(p == parts ? eta_s[i] : eta_s[i - 1] + w * ds);
    }
  }
  return std::nullopt;
}

// Feasibility pre-check (header): the fastest (v_k = v_max for k >= 1) and slowest
// (v_k = v_min) reachable node positions against s_hat, exact one-sided necessary
// conditions of the QP.
std::optional<Failure> PreCheckFeasibility(const MpcOptions& o, const TimeGrid& grid, double s0,
                                           double v0) {
  const std::vector<double>& t_node = grid.t;
  const std::vector<double>& s_hat = grid.s_hat;
  double s_far = s0, s_near = s0;
  for (std::size_t k = 0; k + 1 < t_node.size(); ++k) {
    const double h = t_node[k + 1] - t_node[k];
    const double v_far = k == 0 ? v0 : o.v_max_mps, v_near = k == 0 ? v0 : o.v_min_mps;
    // Trapezoid = the zero-order-hold position update with v_{k+1} at the bound.
    s_far += 0.5 * h * (v_far + o.v_max_mps);
    s_near += 0.5 * h * (v_near + o.v_min_mps);
    const double eps = 1e-6 * std::max(1.0, o.d_max_m);
    if (s_hat[k + 1] - s_far > o.d_max_m + eps)
      return Failure{MpcStatus::kInfeasible,
                     "even at mpc.v_max_mps = " + FormatValue(o.v_max_mps) + " the plan falls " +
                         Fmt("%.1f", s_hat[k + 1] - s_far) + " m behind the ETA at t = " +
                         Fmt("%.1f", t_node[k + 1]) + " s (s_hat = " + Fmt("%.1f", s_hat[k + 1]) +
                         " m), more than mpc.d_max_m = " + FormatValue(o.d_max_m) +
                         "; raise mpc.v_max_mps or mpc.d_max_m"};
    if (s_near - s_hat[k + 1] > eps)
      return Failure{MpcStatus::kInfeasible,
                     "even at mpc.v_min_mps = " + FormatValue(o.v_min_mps) +
                         " the plan gets ahead of the ETA at t = " + Fmt("%.1f", t_node[k + 1]) +
                         " s (s_hat = " + Fmt("%.1f", s_hat[k + 1]) +
                         " m): traffic is slower than mpc.v_min_mps; lower it"};
  }
  return std::nullopt;
}

// Step 3 (header), the QP's data. Starting point: on the ETA (d = 0), at its segment speeds
// (clamped to [v_min, v_max]).
QpData MakeQp(const MpcOptions& o, const TimeGrid& grid, double v0) {
  const std::size_t M = grid.t.size() - 1;
  QpData q;
  q.h.resize(M);
  q.ds_hat.resize(M);
  for (std::size_t k = 0; k < M; ++k) {
    q.h[k] = grid.t[k + 1] - grid.t[k];
    q.ds_hat[k] = grid.s_hat[k + 1] - grid.s_hat[k];
  }
  q.d_max = o.d_max_m;
  q.v_min = o.v_min_mps;
  q.v_max = o.v_max_mps;
  q.v0 = v0;
  q.x_start.assign(2 * M + 2, 0.0);
  q.x_start[M + 1] = v0;
  for (std::size_t k = 1; k <= M; ++k)
    q.x_start[M + 1 + k] = std::clamp(q.ds_hat[k - 1] / q.h[k - 1], o.v_min_mps, o.v_max_mps);
  return q;
}

// Step 3 (header), the solve: Mehrotra's predictor-corrector (`fast`), and only when it does
// not succeed Ipopt's default filter line search (`robust`). Fills rep's solver fields,
// *ist (the last attempt's status) and *ipopt_line (the outcome for the message); fails
// unless Ipopt solved the QP (to the acceptable level at least) and returned a point.
std::optional<Failure> SolveQp(Ipopt::IpoptApplication& fast, Ipopt::IpoptApplication& robust,
                               const MpcOptions& o, QpData* q, MpcReport* rep,
                               Ipopt::ApplicationReturnStatus* ist, std::string* ipopt_line) {
  *ist = Ipopt::Internal_Error;
  rep->solver_called = true;
  std::string attempts;  // "" or the note that the fast attempt failed
  auto solve = [&](Ipopt::IpoptApplication& app) {
    q->x.clear();
    Ipopt::SmartPtr<Ipopt::TNLP> nlp = new QpTnlp(q);
    *ist = app.OptimizeTNLP(nlp);
    Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app.Statistics();
    if (Ipopt::IsValid(stats)) rep->iterations += stats->IterationCount();
  };
  try {
    solve(fast);
    if (*ist != Ipopt::Solve_Succeeded && *ist != Ipopt::Solved_To_Acceptable_Level) {
      attempts = " (after Mehrotra: " + std::string(IpoptStatusName(*ist)) + " in " +
                 std::to_string(rep->iterations) + ")";
      solve(robust);
    }
  } catch (const std::exception& e) {
    rep->ipopt_status = "exception";
    return Failure{MpcStatus::kSolverError, std::string("Ipopt threw: ") + e.what()};
  }
  rep->ipopt_status = IpoptStatusName(*ist);
  rep->objective = q->objective;
  *ipopt_line = "ipopt " + rep->ipopt_status + ", " + std::to_string(rep->iterations) +
                " iterations" + attempts;
  if (*ist == Ipopt::Infeasible_Problem_Detected)
    return Failure{MpcStatus::kInfeasible,
                   *ipopt_line + ": no trajectory within mpc.d_max_m = " + FormatValue(o.d_max_m) +
                       " behind the ETA with speeds in [mpc.v_min_mps, mpc.v_max_mps] = [" +
                       FormatValue(o.v_min_mps) + ", " + FormatValue(o.v_max_mps) + "]"};
  if (*ist == Ipopt::Maximum_Iterations_Exceeded)
    return Failure{MpcStatus::kMaxIterations,
                   *ipopt_line + ", mpc.max_iterations = " + std::to_string(o.max_iterations)};
  if (*ist != Ipopt::Solve_Succeeded && *ist != Ipopt::Solved_To_Acceptable_Level)
    return Failure{MpcStatus::kSolverError, *ipopt_line};
  if (q->x.size() != 2 * q->h.size() + 2)
    return Failure{MpcStatus::kSolverError, *ipopt_line + ": no result"};
  return std::nullopt;
}

// Step 3 (header), the result: the trajectory (s = s_hat - d, a_k = (v_{k+1} - v_k) / h_k)
// and every constraint checked at it (the solver's tolerances are on a scaled problem).
// Fills *traj and rep's max_delay_m and max_violation; fails on a violation above
// 100 * mpc.tolerance.
std::optional<Failure> CheckResult(const MpcOptions& o, const TimeGrid& grid, const QpData& q,
                                   const std::string& ipopt_line, MpcTrajectory* traj,
                                   MpcReport* rep) {
  const std::size_t M = q.h.size();
  traj->t_s = grid.t;
  traj->s_hat_m = grid.s_hat;
  traj->s_m.resize(M + 1);
  traj->v_mps.assign(q.x.begin() + (M + 1), q.x.end());
  traj->a_mps2.resize(M);
  double viol = 0.0, max_delay = 0.0;
  for (std::size_t k = 0; k <= M; ++k) {
    const double d = q.x[k], v = traj->v_mps[k];
    traj->s_m[k] = grid.s_hat[k] - d;
    max_delay = std::max(max_delay, d);
    viol = std::max({viol, -d, d - o.d_max_m, o.v_min_mps - v, v - o.v_max_mps});
    if (k < M) {
      const double h = q.h[k];
      traj->a_mps2[k] = (traj->v_mps[k + 1] - v) / h;
      viol = std::max(viol,
                      std::fabs(q.x[k + 1] - d + 0.5 * h * (v + traj->v_mps[k + 1]) - q.ds_hat[k]));
    }
  }
  rep->max_delay_m = max_delay;
  rep->max_violation = viol;
  const double check_tol = 100.0 * o.tolerance;
  if (!(viol <= check_tol))
    return Failure{MpcStatus::kSolverError, ipopt_line + ", but a constraint is violated by " +
                                                Fmt("%.3g", viol) + " > " + Fmt("%.3g", check_tol)};
  return std::nullopt;
}

// Step 4 (header): the target speed by position. Inside the plan the constant-acceleration
// kinematics of the zero-order hold, from its end to s_l the last planned speed, beyond the
// horizon end s_l the smoothed profile vbar.
void TargetByPosition(const double* grid_x, const double* vbar, std::size_t n, double s_l,
                      const MpcTrajectory& traj, double* target) {
  const double snap = HorizonSnap(s_l);
  const std::size_t M = traj.a_mps2.size();
  std::size_t k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = grid_x[i];
    if (x > s_l + snap) {
      target[i] = vbar[i];
    } else if (x >= traj.s_m[M]) {
      target[i] = traj.v_mps[M];
    } else {
      while (k + 1 < M && traj.s_m[k + 1] < x) ++k;
      const double vk = traj.v_mps[k], vk1 = traj.v_mps[k + 1];
      const double v2 = vk * vk + 2.0 * traj.a_mps2[k] * (x - traj.s_m[k]);
      // The kinematic formula is exact; the clamp only absorbs the solver's residual.
      target[i] = std::clamp(std::sqrt(std::max(0.0, v2)), std::min(vk, vk1), std::max(vk, vk1));
    }
  }
}

// The one-line outcome of a plan that is used (MpcReport::message).
std::string SolvedMessage(const MpcReport& rep, const std::string& ipopt_line, double s0) {
  std::ostringstream msg;
  msg << MpcStatusName(rep.status) << ": " << ipopt_line << ", objective "
      << Fmt("%.4g", rep.objective) << " m^2/s^3, " << rep.steps << " steps, horizon "
      << Fmt("%.0f", rep.horizon_end_m - s0) << " m / " << Fmt("%.1f", rep.horizon_s)
      << " s, max delay " << Fmt("%.1f", rep.max_delay_m) << " m";
  return msg.str();
}

}  // namespace

MpcPlanner::MpcPlanner(MpcOptions opts) : opts_(std::move(opts)), solver_(new Solver) {
  opts_.Validate("mpc");
  solver_->fast = MakeIpopt(opts_, true, std::min(opts_.max_iterations, kMehrotraMaxIterations));
  solver_->robust = MakeIpopt(opts_, false, opts_.max_iterations);
}

MpcPlanner::~MpcPlanner() = default;

// The paper's optimal planner (header, steps 1-4), each step a function above; any failure
// returns the smoothed profile with the reason (fallback).
MpcReport MpcPlanner::Plan(const double* grid_x, const double* vbar, std::size_t n,
                           double* target) {
  const auto t_begin = std::chrono::steady_clock::now();
  CheckPlanInput(grid_x, vbar, n);
  const MpcOptions& o = opts_;
  MpcReport rep;
  traj_ = MpcTrajectory();
  auto elapsed_ms = [&] {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_begin)
        .count();
  };
  auto fallback = [&](const Failure& f) {
    rep.status = f.status;
    rep.message =
        std::string("fallback to the smoothed profile: ") + MpcStatusName(f.status) + ": " + f.why;
    std::copy(vbar, vbar + n, target);
    rep.solve_ms = elapsed_ms();
    return rep;
  };

  // Step 1: the ETA grid and eq. (ETA).
  const double s0 = grid_x[0];
  const double s_l = BuildEtaGrid(grid_x, vbar, n, o, &eta_s_, &eta_v_, &eta_t_);
  rep.horizon_end_m = s_l;
  rep.horizon_s = eta_t_.back();

  // Step 2: the refined time grid T^p.
  TimeGrid grid;
  if (auto f = RefineTimeGrid(eta_s_, eta_t_, o.time_step_s, &grid)) return fallback(*f);
  rep.steps = grid.t.size() - 1;
  const double v0 = std::clamp(vbar[0], o.v_min_mps, o.v_max_mps);

  // Feasibility pre-check: Ipopt is not called on a QP proved infeasible.
  if (auto f = PreCheckFeasibility(o, grid, s0, v0)) return fallback(*f);

  // Step 3: the QP, its solve and the check of its result.
  QpData q = MakeQp(o, grid, v0);
  Ipopt::ApplicationReturnStatus ist = Ipopt::Internal_Error;
  std::string ipopt_line;
  if (auto f = SolveQp(*solver_->fast, *solver_->robust, o, &q, &rep, &ist, &ipopt_line))
    return fallback(*f);
  if (auto f = CheckResult(o, grid, q, ipopt_line, &traj_, &rep)) return fallback(*f);

  // Step 4: the target speed by position.
  TargetByPosition(grid_x, vbar, n, s_l, traj_, target);
  rep.status = ist == Ipopt::Solve_Succeeded ? MpcStatus::kSolved : MpcStatus::kAcceptable;
  rep.solve_ms = elapsed_ms();
  rep.message = SolvedMessage(rep, ipopt_line, s0);
  return rep;
}

}  // namespace vsl::control
