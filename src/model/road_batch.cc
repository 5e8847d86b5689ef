// A batch of independent roads stepped in parallel (TBB over roads). Each road has its own
// workspace and time step and is advanced by exactly the same sequence of operations
// whatever thread runs it, so results are bit-identical for any thread count.
#include "src/model/road_batch.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <stdexcept>
#include <utility>

namespace vsl::model {

RoadBatch::RoadBatch(std::vector<RoadModel> models, std::vector<RoadData> data)
    : models_(std::move(models)), data_(std::move(data)), ws_(models_.size()) {
  if (models_.size() != data_.size()) {
    throw std::invalid_argument("RoadBatch: " + std::to_string(models_.size()) + " models but " +
                                std::to_string(data_.size()) + " data");
  }
}

void RoadBatch::AdvanceTo(double t_end, int threads) {
  auto body = [&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, size(), 1), [&](const tbb::blocked_range<int>& r) {
      for (int i = r.begin(); i < r.end(); ++i) {
        model::AdvanceTo(models_[i], data_[i], t_end, ws_[i]);
      }
    });
  };
  if (threads > 0) {
    tbb::task_arena arena(threads);
    arena.execute(body);
  } else {
    body();
  }
}

}  // namespace vsl::model
