#include "src/planner/frontier_predictor.h"

#include <ATen/Parallel.h>
#include <torch/script.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "src/design/profile.h"
#include "src/planner/torchscript_contract.h"
#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

[[noreturn]] void Mismatch(const std::string& path, const std::string& what) {
  throw InputError(path + ": incompatible TSE predictor: " + what);
}

}  // namespace

struct TorchFrontierModel::Impl {
  torch::jit::Module module;
};

TorchFrontierModel::TorchFrontierModel() : impl_(std::make_unique<Impl>()) {}
TorchFrontierModel::~TorchFrontierModel() = default;

std::unique_ptr<TorchFrontierModel> TorchFrontierModel::Load(const std::string& path) {
  std::unique_ptr<TorchFrontierModel> p(new TorchFrontierModel());
  p->path_ = path;
  ScriptContract sc(path, "TSE predictor");
  auto integer = [&](const char* name) { return sc.Int(name); };
  auto number = [&](const char* name) { return sc.Number(name); };
  const int64_t fv = integer("format_version");
  if (fv != kTsePredictorFormatVersion)
    Mismatch(path, "attribute 'format_version' is " + std::to_string(fv) + ", this build reads " +
                       std::to_string(kTsePredictorFormatVersion));
  p->contract_.segment_position_m = sc.Vector("segment_position_m", 0);
  tse::PredictorContract& c = p->contract_;
  const int64_t h = integer("history_steps");
  if (h < 1 || h > 1000) Mismatch(path, "attribute 'history_steps' must be in [1, 1000]");
  c.history_steps = static_cast<int>(h);
  c.step_s = number("step_s");
  c.horizon_s = number("horizon_s");
  c.threshold = number("threshold");
  c.congested_speed_mps = number("congested_speed_mps");
  c.min_speed_drop_mps = number("min_speed_drop_mps");
  try {
    c.Validate(path);
  } catch (const InputError& e) {
    Mismatch(path, std::string("attribute ") + (std::string(e.what()).substr(path.size() + 2)));
  }
  torch::jit::Module& m = sc.module();
  if (m.hasattr("fill_max_match_distance_m"))
    p->fill_.max_match_distance_m = number("fill_max_match_distance_m");
  if (m.hasattr("fill_new_frontier_speed_mps"))
    p->fill_.new_frontier_speed_mps = number("fill_new_frontier_speed_mps");
  if (m.hasattr("fill_vanish")) {
    const c10::IValue v = m.attr("fill_vanish");
    const std::string s = v.isString() ? v.toStringRef() : std::string("?");
    if (s != "hold" && s != "dissolve")
      Mismatch(path, "attribute 'fill_vanish' must be \"hold\" or \"dissolve\"");
    p->fill_.vanish = s == "dissolve" ? tse::VanishMode::kDissolve : tse::VanishMode::kHold;
  }
  try {
    p->fill_.Validate("attribute fill");
  } catch (const InputError& e) {
    Mismatch(path, e.what());
  }
  if (m.hasattr("created_by") && m.attr("created_by").isString())
    p->created_by_ = m.attr("created_by").toStringRef();
  p->impl_->module = m;

  // Probe: uniform 0 and 30 m/s.
  const std::size_t s = c.segment_position_m.size();
  std::vector<float> probe(2 * h * s);
  std::fill(probe.begin() + h * s, probe.end(), 30.0f);
  const double tod[2] = {27000.0, 27000.0};
  std::vector<float> out(2 * s);
  p->Probabilities(probe.data(), tod, 2, out.data());
  for (float v : out)
    if (!(v >= 0.0f && v <= 1.0f)) Mismatch(path, "probe: forward returned a value outside [0, 1]");
  return p;
}

void TorchFrontierModel::Probabilities(const float* speed, const double* time_of_day_s,
                                       std::size_t batch, float* out) {
  c10::InferenceMode guard;
  const int64_t b = static_cast<int64_t>(batch), h = contract_.history_steps,
                s = static_cast<int64_t>(contract_.segment_position_m.size());
  const torch::Tensor in = torch::from_blob(const_cast<float*>(speed), {b, h, s}, torch::kFloat32);
  const torch::Tensor tod =
      torch::from_blob(const_cast<double*>(time_of_day_s), {b}, torch::kFloat64)
          .to(torch::kFloat32);
  c10::IValue r;
  try {
    r = impl_->module.forward({in, tod});
  } catch (const std::exception& e) {
    Mismatch(path_, "forward(speed[" + std::to_string(b) + ", " + std::to_string(h) + ", " +
                        std::to_string(s) + "], time_of_day_s[" + std::to_string(b) +
                        "]) failed: " + FirstLine(e.what()));
  }
  if (!r.isTensor()) Mismatch(path_, "forward must return a Tensor");
  torch::Tensor t = r.toTensor();
  if (t.dim() != 2 || t.size(0) != b || t.size(1) != s) {
    std::ostringstream os;
    os << "forward must return [" << b << ", " << s << "], got " << t.sizes();
    Mismatch(path_, os.str());
  }
  t = t.to(torch::kFloat32).contiguous();
  const float* p = t.data_ptr<float>();
  for (int64_t i = 0; i < b * s; ++i) {
    if (!std::isfinite(p[i])) Mismatch(path_, "forward returned a non-finite probability");
    out[i] = p[i];
  }
}

std::string TorchFrontierModel::Describe() const {
  std::ostringstream os;
  os << path_ << " (TSE predictor, " << contract_.segment_position_m.size() << " segments "
     << contract_.segment_position_m.front() << ".." << contract_.segment_position_m.back()
     << " m, horizon " << contract_.horizon_s << " s, created_by '" << created_by_ << "')";
  return os.str();
}

std::shared_ptr<tse::FramePredictor> LoadTsePredictor(const std::string& path) {
  at::set_num_threads(1);
  std::shared_ptr<TorchFrontierModel> m = TorchFrontierModel::Load(path);
  const tse::FillOptions fill = m->fill();
  return std::make_shared<tse::FramePredictor>(m, fill);
}

std::shared_ptr<tse::FramePredictor> LoadObservationPredictor(const std::string& predictor,
                                                              const std::string& config_name) {
  if (predictor == "none") return nullptr;
  try {
    return LoadTsePredictor(predictor);
  } catch (const InputError& e) {
    throw InputError(config_name + ": key 'observation.predictor': " + e.what());
  }
}

TseSnapshot PredictSnapshot(const tse::SpeedPredictor& p, const std::vector<TseSnapshot>& history,
                            double utc_offset_s, const std::string& what) {
  if (history.empty()) throw InputError(what + ": no TSE snapshot to predict from");
  const TseSnapshot& latest = history.back();
  const std::vector<double>& px = p.segment_positions_m();
  const double lo = latest.position_m.front(), hi = latest.position_m.back();
  if (px.front() < lo - 1e-6 || px.back() > hi + 1e-6)
    throw InputError(what + ": the predictor's segment_position_m [" + FormatValue(px.front()) +
                     ", " + FormatValue(px.back()) + "] m is not covered by the TSE positions [" +
                     FormatValue(lo) + ", " + FormatValue(hi) + "] m of " + latest.source);
  const int h = p.history_steps();
  std::vector<std::vector<double>> rows(static_cast<std::size_t>(h),
                                        std::vector<double>(px.size()));
  std::vector<const double*> ptr(static_cast<std::size_t>(h));
  for (int k = 0; k < h; ++k) {
    const double want =
        latest.time_s - static_cast<double>(h - 1 - k) * p.step_s() + 0.5 * p.step_s();
    std::size_t pick = 0;
    for (std::size_t i = 0; i < history.size(); ++i)
      if (history[i].time_s <= want) pick = i;
    const design::SpeedProfile prof(history[pick].position_m, history[pick].speed_mps);
    prof.Evaluate(px.data(), px.size(), rows[k].data());
    ptr[k] = rows[k].data();
  }
  double tod = std::fmod(latest.time_s + utc_offset_s, 86400.0);
  if (tod < 0.0) tod += 86400.0;
  std::vector<double> pred(px.size());
  p.Predict(ptr.data(), tod, pred.data());
  const design::SpeedProfile forecast(px, pred);
  TseSnapshot out = latest;
  for (std::size_t i = 0; i < out.position_m.size(); ++i) {
    const double x = out.position_m[i];
    if (x >= px.front() && x <= px.back()) out.speed_mps[i] = std::max(0.0, forecast(x));
  }
  return out;
}

}  // namespace vsl::planner
