// Test glue: a ControlPipeline with its policy, the way `vsl plan` drives it (the policy is
// checked against the corridor, Update queries it).
#ifndef VSL_TESTS_CONTROL_TEST_PLANNER_H_
#define VSL_TESTS_CONTROL_TEST_PLANNER_H_

#include <memory>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/pipeline.h"
#include "src/io/config.h"
#include "src/util/input_error.h"

namespace vsl::control {

class TestPlanner {
 public:
  TestPlanner(const ControlOptions& o, std::shared_ptr<BufferPolicy> p,
              TargetMode mode = TargetMode::kDesign)
      : policy_(Checked(o, std::move(p))),
        pipe_(o, mode, policy_ ? policy_->obs_positions_m() : std::vector<double>{}) {}
  void AddHistory(const TseSnapshot& s) { pipe_.AddHistory(s); }
  Plan Update(const TseSnapshot& s, const std::vector<Ping>& pings, double now) {
    return pipe_.Update(s, pings, now, policy_.get());
  }
  void Update(const TseSnapshot& s, const std::vector<Ping>& pings, double now, Plan* out) {
    pipe_.Update(s, pings, now, policy_.get(), out);
  }
  std::size_t updates() const { return pipe_.updates(); }
  std::optional<double> last_time_s() const { return pipe_.last_time_s(); }
  const std::vector<double>& grid() const { return pipe_.grid(); }
  ControlPipeline& pipeline() { return pipe_; }

 private:
  static std::shared_ptr<BufferPolicy> Checked(const ControlOptions& o,
                                               std::shared_ptr<BufferPolicy> p) {
    if (p) CheckPolicyCompatible(*p, o, p->Describe());
    return p;
  }
  std::shared_ptr<BufferPolicy> policy_;
  ControlPipeline pipe_;
};

// The message ParseControlOptions + CheckAllKeysUsed give for a config text named p.toml,
// or "no error".
inline std::string ControlConfigError(const std::string& toml) {
  try {
    io::Config c = io::Config::FromString(toml, "p.toml");
    ParseControlOptions(c);
    c.CheckAllKeysUsed();
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace vsl::control

#endif  // VSL_TESTS_CONTROL_TEST_PLANNER_H_
