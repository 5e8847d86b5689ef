#include "agents/tse/options.h"

#include <algorithm>
#include <cmath>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

// [tse.<name>] through O's key list: read, then checked with the keys' locations; absent:
// the defaults, checked.
template <class O>
O FromTable(const std::optional<io::ConfigTable>& tse, const char* name) {
  O o;
  std::optional<io::ConfigTable> t;
  if (tse) t = tse->GetTable(name);
  if (t) {
    io::ReadFields(*t, o);
    io::WithKeyLocations(t->config(), [&] { o.Validate(); });
  }
  o.Validate();
  return o;
}

}  // namespace

void TseModelOptions::Validate() const { io::CheckFields("tse.model", *this); }

TseModelOptions TseModelOptions::FromConfig(const std::optional<io::ConfigTable>& tse) {
  return FromTable<TseModelOptions>(tse, "model");
}

void TseTrainOptions::Validate() const { io::CheckFields("tse.train", *this); }

TseTrainOptions TseTrainOptions::FromConfig(const std::optional<io::ConfigTable>& tse) {
  return FromTable<TseTrainOptions>(tse, "train");
}

double TseLearningRate(const TseTrainOptions& o, int64_t step, int64_t total_steps) {
  const double lr = o.learning_rate;
  const double w = static_cast<double>(o.warmup_steps);
  const double s = static_cast<double>(std::max<int64_t>(1, step));
  if (w > 0.0 && s <= w) return lr * s / w;  // linear warm-up
  if (o.lr_schedule == "constant") return lr;
  if (o.lr_schedule == "inverse_sqrt")
    return lr * std::sqrt(std::max(w, 1.0) / s);  // Vaswani eq. 3
  // Cosine (Loshchilov & Hutter 2017, no restarts) from the end of the warm-up to the last step.
  const double span = std::max(1.0, static_cast<double>(total_steps) - w);
  const double f = std::clamp((s - w) / span, 0.0, 1.0);
  const double lo = o.lr_final_fraction * lr;
  return lo + 0.5 * (lr - lo) * (1.0 + std::cos(M_PI * f));
}

}  // namespace vsl::agents
