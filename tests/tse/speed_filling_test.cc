// Speed filling (paper, Figure "prediction" (c)) on synthetic frontiers.
#include "src/tse/speed_filling.h"

#include <gtest/gtest.h>

#include <vector>

#include "src/tse/dataset.h"
#include "src/tse/frontier_tracking.h"

namespace vsl::tse {
namespace {

constexpr double kFree = 28.0, kSlow = 6.0;
constexpr int kSegs = 25;

std::vector<double> Centres() {
  std::vector<double> x;
  for (int j = 0; j < kSegs; ++j) x.push_back(200.0 + 400.0 * j);
  return x;
}

// A jam occupying segments [tail, head], the congested speed rising slowly towards the head
// so that the speed array inside the slot is not constant.
std::vector<double> Jam(int tail, int head) {
  std::vector<double> v(kSegs, kFree);
  for (int j = tail; j <= head; ++j) v[j] = kSlow + 0.5 * (j - tail);
  return v;
}

std::vector<uint8_t> FlagAt(int j) {
  std::vector<uint8_t> f(kSegs, 0);
  f[j] = 1;
  return f;
}

TEST(SpeedFilling, MovingFrontierCarriesItsSlot) {
  // A shockwave: the jam [12, 16] moves 3 segments upstream (1200 m in 3 minutes).
  const auto x = Centres();
  const auto v = Jam(12, 16);
  const design::FrontierOptions fo;
  std::vector<double> out(kSegs);
  FillReport rep;
  FillPredictedSpeeds(fo, FillOptions{}, x.data(), v.data(), FlagAt(13).data(), kSegs, out.data(),
                      &rep);
  EXPECT_EQ(rep.current, 1);
  EXPECT_EQ(rep.linked, 1);
  EXPECT_EQ(rep.appeared, 0);
  EXPECT_EQ(rep.vanished, 0);
  const auto want = Jam(9, 13);
  for (int j = 0; j < kSegs; ++j) EXPECT_NEAR(out[j], want[j], 1e-12) << "segment " << j;
  // The filled profile has its frontier where it was predicted.
  EXPECT_EQ(FrontierVector(fo, x.data(), out.data(), kSegs), FlagAt(13));
}

TEST(SpeedFillingTest, CompressionAtTheRoadStart) {
  // The slot would move past the road's upstream end: it is compressed against it.
  const auto x = Centres();
  const auto v = Jam(1, 4);
  const design::FrontierOptions fo;
  std::vector<double> out(kSegs);
  FillPredictedSpeeds(fo, FillOptions{}, x.data(), v.data(), FlagAt(2).data(), kSegs, out.data());
  EXPECT_EQ(FrontierVector(fo, x.data(), out.data(), kSegs), FlagAt(2));
  for (int j = 3; j < kSegs; ++j) EXPECT_NEAR(out[j], kFree, 1e-12) << j;
  for (int j = 0; j <= 2; ++j) EXPECT_LT(out[j], fo.congested_speed_mps) << j;
}

TEST(SpeedFilling, StandingFrontierIsPersistence) {
  const auto x = Centres();
  const auto v = Jam(15, 20);
  std::vector<double> out(kSegs);
  FillPredictedSpeeds(design::FrontierOptions{}, FillOptions{}, x.data(), v.data(),
                      FlagAt(20).data(), kSegs, out.data());
  for (int j = 0; j < kSegs; ++j) EXPECT_DOUBLE_EQ(out[j], v[j]);
}

TEST(SpeedFilling, VanishingAndAppearingFrontiers) {
  const auto x = Centres();
  const design::FrontierOptions fo;
  // No predicted frontier: with "dissolve" the jam dissolves into the free flow around it,
  // with "hold" (default) it stays as observed.
  std::vector<double> out(kSegs);
  FillReport rep;
  const std::vector<uint8_t> none(kSegs, 0);
  const auto v = Jam(10, 12);
  FillOptions dissolve;
  dissolve.vanish = VanishMode::kDissolve;
  FillPredictedSpeeds(fo, dissolve, x.data(), v.data(), none.data(), kSegs, out.data(), &rep);
  EXPECT_EQ(rep.vanished, 1);
  for (int j = 0; j < kSegs; ++j) EXPECT_NEAR(out[j], kFree, 1e-12);
  FillPredictedSpeeds(fo, FillOptions{}, x.data(), v.data(), none.data(), kSegs, out.data(), &rep);
  EXPECT_EQ(rep.vanished, 1);
  for (int j = 0; j < kSegs; ++j) EXPECT_DOUBLE_EQ(out[j], v[j]);
  // A frontier far from any current one appears with the current congested speed.
  FillPredictedSpeeds(fo, FillOptions{}, x.data(), v.data(), FlagAt(22).data(), kSegs, out.data(),
                      &rep);
  EXPECT_EQ(rep.appeared, 1);
  EXPECT_EQ(rep.vanished, 1);
  EXPECT_DOUBLE_EQ(out[22], v[12]);  // the current frontier's congested-side speed
  std::vector<uint8_t> both = FlagAt(22);
  both[12] = 1;  // held
  EXPECT_EQ(FrontierVector(fo, x.data(), out.data(), kSegs), both);
}

TEST(FrontierTracking, ConstantVelocityExtrapolatesTheTrack) {
  // Head moves one segment (400 m) upstream per minute over a 6-minute window: in 3
  // minutes it is 3 segments further upstream.
  const auto x = Centres();
  std::vector<double> window;
  for (int k = 0; k < 6; ++k) {
    const auto v = Jam(8 - k + 5, 18 - k);
    window.insert(window.end(), v.begin(), v.end());
  }
  const design::FrontierOptions fo;
  const auto pos = ExtrapolateFrontiers(fo, window.data(), 6, x.data(), kSegs, 60.0, 180.0);
  ASSERT_EQ(pos.size(), 1u);
  // Newest head: segment 13, at edge 5600 m; speed -400 m / 60 s.
  EXPECT_NEAR(pos[0], 5600.0 - 1200.0, 1e-6);
  EXPECT_EQ(FlagsFromPositions(pos, x.data(), kSegs), FlagAt(10));
  // Off the road: dropped.
  EXPECT_EQ(FlagsFromPositions({-3000.0}, x.data(), kSegs), std::vector<uint8_t>(kSegs, 0));
  const std::vector<uint8_t> f = FlagAt(4);
  EXPECT_EQ(FrontierPositions(f.data(), x.data(), kSegs), std::vector<double>{2000.0});
}

}  // namespace
}  // namespace vsl::tse
