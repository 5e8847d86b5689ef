// Observation memory (issue 27): the ring's row layout, the planner's MemoryPolicy (rows,
// actions, staleness, state text).
#include "src/control/observation_memory.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::control {
namespace {

TEST(MemoryLayout, DimAndValidation) {
  EXPECT_EQ((MemoryLayout{}).Dim(13), 13u);
  EXPECT_FALSE((MemoryLayout{}).on());
  EXPECT_EQ((MemoryLayout{3, 2}).Dim(13), 41u);
  EXPECT_TRUE((MemoryLayout{1, 1}).on());
  EXPECT_NO_THROW((MemoryLayout{64, 64}).Validate("observation"));
  try {
    MemoryLayout{0, 0}.Validate("observation");
    FAIL();
  } catch (const KeyError& e) {
    EXPECT_NE(std::string(e.what()).find("observation.memory_snapshots"), std::string::npos);
  }
  EXPECT_THROW((MemoryLayout{1, -1}).Validate("observation"), KeyError);
  EXPECT_THROW((MemoryLayout{1, 65}).Validate("observation"), KeyError);
}

TEST(ObservationMemory, RowsAreNewestFirstAndTheFirstObservationFillsTheSlots) {
  ObservationMemory m({3, 2}, 2);
  EXPECT_TRUE(m.empty());
  std::vector<float> row(8);
  const float a[2] = {1, 2}, b[2] = {3, 4}, c[2] = {5, 6}, d[2] = {7, 8};
  m.PushSnapshot(a);
  m.Write(row.data());
  EXPECT_EQ(row, (std::vector<float>{1, 2, 1, 2, 1, 2, 0, 0}));
  m.PushAction(0.25);
  m.PushSnapshot(b);
  m.Write(row.data());
  EXPECT_EQ(row, (std::vector<float>{3, 4, 1, 2, 1, 2, 0.25f, 0}));
  m.PushAction(0.2);
  m.PushSnapshot(c);
  m.PushAction(0.3);
  m.PushSnapshot(d);
  m.Write(row.data());
  EXPECT_EQ(row, (std::vector<float>{7, 8, 5, 6, 3, 4, 0.3f, 0.2f}));
  m.Reset();
  EXPECT_TRUE(m.empty());
  m.PushSnapshot(a);
  m.Write(row.data());
  EXPECT_EQ(row, (std::vector<float>{1, 2, 1, 2, 1, 2, 0, 0}));
  // Memoryless: the row is the observation itself.
  ObservationMemory plain({}, 2);
  std::vector<float> one(2);
  plain.PushSnapshot(c);
  plain.PushAction(0.1);
  plain.Write(one.data());
  EXPECT_EQ(one, (std::vector<float>{5, 6}));
  EXPECT_THROW(m.Restore({1, 2}, {0, 0}, true), std::invalid_argument);
}

// Records the stacked rows it is queried with; answers rho_b = 0.1 + row's first value / 100.
class StackedRecorder : public BufferPolicy {
 public:
  explicit StackedRecorder(MemoryLayout l) : layout_(l) {}
  const std::vector<double>& obs_positions_m() const override { return obs_; }
  double rho_b_min() const override { return 0.05; }
  double rho_b_max() const override { return 0.5; }
  MemoryLayout memory() const override { return layout_; }
  void Query(const float* obs, std::size_t batch, double* rho_b) override {
    const std::size_t dim = input_dim();
    last.assign(obs, obs + batch * dim);
    for (std::size_t b = 0; b < batch; ++b) rho_b[b] = 0.1 + obs[b * dim] / 100.0;
  }
  std::string Describe() const override { return "recorder"; }
  std::vector<float> last;

 private:
  MemoryLayout layout_;
  std::vector<double> obs_ = {-500.0, 0.0};
};

TEST(MemoryPolicy, StacksEachRowWithItsHistoryAndItsOwnActions) {
  auto inner = std::make_shared<StackedRecorder>(MemoryLayout{2, 1});
  std::shared_ptr<BufferPolicy> p = WithMemory(inner);
  ASSERT_NE(p.get(), inner.get());
  EXPECT_EQ(p->input_dim(), 2u);  // the pipeline's plain rows
  auto plain = std::make_shared<StackedRecorder>(MemoryLayout{});
  EXPECT_EQ(WithMemory(plain).get(), plain.get());  // memoryless: not wrapped
  double rho[2];
  const float u1[4] = {10, 11, 20, 21};
  EXPECT_EQ(p->BeginUpdate(1000.0, 300.0, {0, 1}), "");
  p->Query(u1, 2, rho);
  EXPECT_EQ(inner->last, (std::vector<float>{10, 11, 10, 11, 0, 20, 21, 20, 21, 0}));
  EXPECT_DOUBLE_EQ(rho[0], 0.2);
  const float u2[4] = {12, 13, 22, 23};
  EXPECT_EQ(p->BeginUpdate(1060.0, 300.0, {0, 1}), "");
  p->Query(u2, 2, rho);
  EXPECT_EQ(inner->last, (std::vector<float>{12, 13, 10, 11, 0.2f, 22, 23, 20, 21,
                                             static_cast<float>(0.1 + 20.0 / 100.0)}));
  // The state text round trips into a fresh policy, which continues the same rows.
  const std::string state = dynamic_cast<MemoryPolicy&>(*p).SaveState();
  auto inner2 = std::make_shared<StackedRecorder>(MemoryLayout{2, 1});
  MemoryPolicy q(inner2);
  q.LoadState(state, "state.txt");
  EXPECT_EQ(q.last_time_s(), std::optional<double>(1060.0));
  const float u3[4] = {14, 15, 24, 25};
  p->BeginUpdate(1120.0, 300.0, {0, 1});
  p->Query(u3, 2, rho);
  q.BeginUpdate(1120.0, 300.0, {0, 1});
  q.Query(u3, 2, rho);
  EXPECT_EQ(inner->last, inner2->last);
  // A different row count restarts every row from its observation.
  const float one[2] = {30, 31};
  p->Query(one, 1, rho);
  EXPECT_EQ(inner->last, (std::vector<float>{30, 31, 30, 31, 0}));
  // A gap beyond the staleness reinitialises, with a warning naming the key.
  const std::string w = p->BeginUpdate(1120.0 + 301.0, 300.0, {0, 1});
  EXPECT_NE(w.find("planner.max_snapshot_age_s"), std::string::npos) << w;
  p->Query(u1, 2, rho);
  EXPECT_EQ(inner->last, (std::vector<float>{10, 11, 10, 11, 0, 20, 21, 20, 21, 0}));
  // Two sites in one lane: the ring follows the primary (last) row; the other row is its
  // own observation and the ring's older entries.
  auto inner3 = std::make_shared<StackedRecorder>(MemoryLayout{2, 1});
  MemoryPolicy lane(inner3);
  lane.BeginUpdate(2000.0, 300.0, {0, 0});
  lane.Query(u1, 2, rho);
  EXPECT_EQ(inner3->last, (std::vector<float>{10, 11, 20, 21, 0, 20, 21, 20, 21, 0}));
  const double a1 = rho[1];
  lane.BeginUpdate(2060.0, 300.0, {0, 0});
  lane.Query(u2, 2, rho);
  EXPECT_EQ(inner3->last, (std::vector<float>{12, 13, 20, 21, static_cast<float>(a1), 22, 23, 20,
                                              21, static_cast<float>(a1)}));
  EXPECT_EQ(lane.rows().size(), 1u);
  // A state of another layout is refused, naming the file.
  MemoryPolicy other(std::make_shared<StackedRecorder>(MemoryLayout{3, 1}));
  try {
    other.LoadState(state, "state.txt");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("state.txt"), std::string::npos);
  }
  EXPECT_THROW(other.LoadState("garbage", "g.txt"), InputError);
}

}  // namespace
}  // namespace vsl::control
