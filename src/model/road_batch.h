// A batch of N independent roads stepped together (TBB over roads). Each road keeps its own
// model, data and CFL step, so results are identical for any thread count.
#ifndef VSL_SRC_MODEL_ROAD_BATCH_H_
#define VSL_SRC_MODEL_ROAD_BATCH_H_

#include <vector>

#include "src/model/road.h"
#include "src/model/time_stepper.h"

namespace vsl::model {

class RoadBatch {
 public:
  RoadBatch(std::vector<RoadModel> models, std::vector<RoadData> data);
  int size() const { return static_cast<int>(models_.size()); }
  const RoadModel& model(int i) const { return models_[i]; }
  RoadData& data(int i) { return data_[i]; }
  const RoadData& data(int i) const { return data_[i]; }
  // Advances every road to t_end. threads: 0 = all cores (TBB default), else an upper bound.
  void AdvanceTo(double t_end, int threads = 0);

 private:
  std::vector<RoadModel> models_;
  std::vector<RoadData> data_;
  std::vector<Workspace> ws_;
};

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_ROAD_BATCH_H_
