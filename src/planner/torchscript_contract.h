// Loading a TorchScript archive against a file contract: the one reader of both loaders
// (the buffer policy, policy.h, DESIGN.md section 7; the TSE predictor,
// frontier_predictor.h). It refuses a damaged archive before LibTorch parses it
// (policy_archive.h), loads it in eval mode, requires forward(), and reads typed
// attributes; every failure is a vsl::InputError "<path>: incompatible <kind>: <what>".
// Includes LibTorch: only src/planner sources include this header.
#ifndef VSL_SRC_PLANNER_TORCHSCRIPT_CONTRACT_H_
#define VSL_SRC_PLANNER_TORCHSCRIPT_CONTRACT_H_

#include <torch/script.h>

#include <cstdint>
#include <string>
#include <vector>

namespace vsl::planner {

class ScriptContract {
 public:
  // kind names the file in messages: "policy", "TSE predictor".
  ScriptContract(const std::string& path, const std::string& kind);

  torch::jit::Module& module() { return module_; }
  const std::string& path() const { return path_; }
  bool Has(const std::string& name) const;
  int64_t Int(const std::string& name);
  double Number(const std::string& name);  // a float (an int is accepted), finite
  std::string String(const std::string& name);
  // A 1-D tensor of at least min_size finite values, as doubles.
  std::vector<double> Vector(const std::string& name, std::size_t min_size = 1);
  [[noreturn]] void Fail(const std::string& what) const;

 private:
  c10::IValue Attr(const std::string& name);
  std::string path_, kind_;
  torch::jit::Module module_;
};

// First line of a (long, multi-line) LibTorch error message.
std::string FirstLine(const std::string& s);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_TORCHSCRIPT_CONTRACT_H_
