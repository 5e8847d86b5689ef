// RoadBatch: independent roads, bit-identical results for any thread count.
#include "src/model/road_batch.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

namespace vsl::model {
namespace {

RoadBatch MakeBatch(int n) {
  std::vector<RoadModel> models;
  std::vector<RoadData> data;
  for (int i = 0; i < n; ++i) {
    RoadSpec s;
    s.cells = 200 + 37 * i;
    s.upstream = i % 2 ? UpstreamBoundary::kInflow : UpstreamBoundary::kFree;
    s.downstream = i % 3 ? DownstreamBoundary::kOpen : DownstreamBoundary::kFree;
    ZoneSpec z;
    z.start_m = 1800;
    z.end_m = 2400;
    z.speed_limit_mps = 25;
    z.dynamic = i % 2 == 0;
    z.law = {0.05, 0.25, 10, {}, {}};
    s.zones = {z};
    s.probes_m = {2400};
    models.push_back(BuildRoadModel(s));
    std::vector<double> rho(s.cells);
    for (int j = 0; j < s.cells; ++j) rho[j] = 0.1 + 0.08 * std::sin(0.03 * j * (i + 1));
    RoadData d = InitRoadData(models.back(), rho);
    d.inflow_veh_per_s = 2.0 + 0.2 * i;
    for (int k = 0; k < 3; ++k) {
      AvState av;
      av.position_m = 300.0 + 700.0 * k + 11.0 * i;
      av.max_speed_mps = 8.0 + k;
      av.id = k;
      d.avs.push_back(av);
    }
    data.push_back(std::move(d));
  }
  return RoadBatch(std::move(models), std::move(data));
}

bool Same(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

TEST(RoadBatchTest, SameBitsForOneAndTwoThreads) {
  RoadBatch a = MakeBatch(7);
  RoadBatch b = MakeBatch(7);
  RoadBatch c = MakeBatch(7);
  a.AdvanceTo(120.0, 1);
  b.AdvanceTo(120.0, 2);
  c.AdvanceTo(120.0, 0);
  for (int i = 0; i < a.size(); ++i) {
    for (const RoadBatch* o : {&b, &c}) {
      EXPECT_TRUE(Same(a.data(i).rho, o->data(i).rho)) << i;
      EXPECT_TRUE(Same(a.data(i).gamma, o->data(i).gamma)) << i;
      EXPECT_EQ(a.data(i).cum_outflow_veh, o->data(i).cum_outflow_veh);
      EXPECT_EQ(a.data(i).queue_veh, o->data(i).queue_veh);
      EXPECT_EQ(a.data(i).total_travel_time_veh_s, o->data(i).total_travel_time_veh_s);
      for (size_t k = 0; k < a.data(i).avs.size(); ++k) {
        EXPECT_EQ(a.data(i).avs[k].position_m, o->data(i).avs[k].position_m);
      }
    }
    EXPECT_EQ(a.data(i).t, 120.0);
  }
}

TEST(RoadBatchTest, MatchesSingleRoadStepping) {
  RoadBatch a = MakeBatch(3);
  RoadBatch ref = MakeBatch(3);
  a.AdvanceTo(30.0, 2);
  for (int i = 0; i < ref.size(); ++i) {
    Workspace ws;
    AdvanceTo(ref.model(i), ref.data(i), 30.0, ws);
    EXPECT_TRUE(Same(a.data(i).rho, ref.data(i).rho));
  }
}

TEST(RoadBatchTest, MismatchedSizesThrow) {
  std::vector<RoadModel> models(2);
  std::vector<RoadData> data(1);
  EXPECT_THROW(RoadBatch(std::move(models), std::move(data)), std::invalid_argument);
}

}  // namespace
}  // namespace vsl::model
