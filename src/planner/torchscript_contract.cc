#include "src/planner/torchscript_contract.h"

#include <cmath>
#include <sstream>

#include "src/planner/policy_archive.h"
#include "src/util/input_error.h"

namespace vsl::planner {

std::string FirstLine(const std::string& s) {
  const std::size_t eol = s.find('\n');
  return eol == std::string::npos ? s : s.substr(0, eol);
}

ScriptContract::ScriptContract(const std::string& path, const std::string& kind)
    : path_(path), kind_(kind) {
  // Refuse a corrupt archive before LibTorch allocates what its lengths claim.
  CheckPolicyArchiveFile(path);
  try {
    module_ = torch::jit::load(path);
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot load TorchScript " + kind + ": " + FirstLine(e.what()));
  }
  module_.eval();
  if (!module_.find_method("forward")) Fail("no forward method");
}

void ScriptContract::Fail(const std::string& what) const {
  throw InputError(path_ + ": incompatible " + kind_ + ": " + what);
}

bool ScriptContract::Has(const std::string& name) const { return module_.hasattr(name); }

c10::IValue ScriptContract::Attr(const std::string& name) {
  if (!module_.hasattr(name)) Fail("missing attribute '" + name + "'");
  return module_.attr(name);
}

int64_t ScriptContract::Int(const std::string& name) {
  const c10::IValue v = Attr(name);
  if (!v.isInt()) Fail("attribute '" + name + "' must be an int, got " + v.tagKind());
  return v.toInt();
}

double ScriptContract::Number(const std::string& name) {
  const c10::IValue v = Attr(name);
  double d = 0.0;
  if (v.isDouble()) {
    d = v.toDouble();
  } else if (v.isInt()) {
    d = static_cast<double>(v.toInt());
  } else {
    Fail("attribute '" + name + "' must be a float, got " + v.tagKind());
  }
  if (!std::isfinite(d)) Fail("attribute '" + name + "' is not finite");
  return d;
}

std::string ScriptContract::String(const std::string& name) {
  const c10::IValue v = Attr(name);
  if (!v.isString()) Fail("attribute '" + name + "' must be a str, got " + v.tagKind());
  return v.toStringRef();
}

std::vector<double> ScriptContract::Vector(const std::string& name, std::size_t min_size) {
  const c10::IValue v = Attr(name);
  if (!v.isTensor()) Fail("attribute '" + name + "' must be a Tensor, got " + v.tagKind());
  torch::Tensor t = v.toTensor();
  if (t.dim() != 1 || t.numel() < static_cast<int64_t>(min_size)) {
    std::ostringstream os;
    os << "attribute '" << name << "' must be a 1-D tensor of at least " << min_size
       << " values, got shape " << t.sizes();
    Fail(os.str());
  }
  t = t.to(torch::kFloat64).contiguous();
  const double* d = t.data_ptr<double>();
  std::vector<double> out(d, d + t.numel());
  for (std::size_t i = 0; i < out.size(); ++i)
    if (!std::isfinite(out[i])) Fail(name + "[" + std::to_string(i) + "] is not finite");
  return out;
}

}  // namespace vsl::planner
