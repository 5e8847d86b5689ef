// Dataset layout and labels on a hand-built day; HDF5 round trip; bad files name the field.
#include "src/tse/dataset.h"

#include <gtest/gtest.h>

#include <H5Cpp.h>

#include <filesystem>

#include "src/util/input_error.h"

namespace vsl::tse {
namespace {
namespace fs = std::filesystem;

constexpr double kFree = 28.0, kSlow = 6.0;

// 6 segments (400 m), 10 one-minute frames; a queue [0, head] whose head (last slow
// segment) is segment 4 - k / 3 at frame k: the frontier moves one segment upstream every
// three minutes.
DaySeries HandDay() {
  DaySeries d;
  d.day = 7;
  d.time_of_day0_s = 23400.0;
  for (int k = 0; k < 10; ++k) {
    const int head = 4 - k / 3;
    for (int j = 0; j < 6; ++j) d.speed_mps.push_back(j <= head ? kSlow : kFree);
  }
  return d;
}

TseDataset Empty() {
  TseDataset ds;
  for (int j = 0; j < 6; ++j) ds.segment_position_m.push_back(200.0 + 400.0 * j);
  ds.history_steps = 6;
  ds.step_s = 60.0;
  ds.horizon_s = 180.0;
  ds.congested_speed_mps = 17.88;
  ds.min_speed_drop_mps = 8.94;
  ds.source = "test";
  return ds;
}

TEST(TseDataset, WindowsAndLabelsOfAHandBuiltDay) {
  TseDataset ds = Empty();
  const DaySeries day = HandDay();
  AppendDaySamples(day, &ds);
  // Newest k from H - 1 = 5 to frames - 1 - 3 = 6: two samples.
  ASSERT_EQ(ds.samples(), 2u);
  ds.Validate("test");
  for (std::size_t n = 0; n < 2; ++n) {
    const std::size_t k = 5 + n;
    for (std::size_t h = 0; h < 6; ++h)
      for (std::size_t j = 0; j < 6; ++j)
        EXPECT_EQ(ds.speed(n, h, j), day.speed_mps[(k - 5 + h) * 6 + j]);
    EXPECT_DOUBLE_EQ(ds.time_of_day_s[n], 23400.0 + 60.0 * k);
    EXPECT_EQ(ds.day[n], 7);
    // Label: the frontier at frame k + 3, whose head is 4 - (k + 3) / 3.
    const int head = 4 - static_cast<int>(k + 3) / 3;
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(ds.frontier[n * 6 + j], j == head ? 1 : 0) << "sample " << n << " segment " << j;
      EXPECT_FLOAT_EQ(ds.target_speed_mps[n * 6 + j], j <= head ? kSlow : kFree);
    }
  }
}

TEST(TseDataset, HorizonMustBeAMultipleOfTheStep) {
  TseDataset ds = Empty();
  ds.horizon_s = 90.0;
  ds.step_s = 60.0;
  EXPECT_THROW(AppendDaySamples(HandDay(), &ds), InputError);
}

TEST(TseDataset, RoundTripThroughHdf5) {
  TseDataset ds = Empty();
  AppendDaySamples(HandDay(), &ds);
  ds.config = "[tse.data]\nhistory_steps = 6\n";
  const std::string path = (fs::temp_directory_path() / "vsl_tse_dataset_rt.h5").string();
  WriteTseDataset(path, ds);
  const TseDataset r = ReadTseDataset(path);
  EXPECT_EQ(r.segment_position_m, ds.segment_position_m);
  EXPECT_EQ(r.history_steps, 6);
  EXPECT_EQ(r.speed_mps, ds.speed_mps);
  EXPECT_EQ(r.time_of_day_s, ds.time_of_day_s);
  EXPECT_EQ(r.frontier, ds.frontier);
  EXPECT_EQ(r.target_speed_mps, ds.target_speed_mps);
  EXPECT_EQ(r.day, ds.day);
  EXPECT_EQ(r.config, ds.config);
  EXPECT_DOUBLE_EQ(r.congested_speed_mps, 17.88);
  fs::remove(path);
}

// A file in the same layout written by another program (float64 speeds, int64 labels):
// the loader converts; a label of 2 is rejected naming the dataset.
TEST(TseDataset, ReadsForeignTypesAndNamesTheBadField) {
  const std::string path = (fs::temp_directory_path() / "vsl_tse_dataset_foreign.h5").string();
  auto write = [&](int64_t label_value, bool with_day) {
    H5::H5File f(path, H5F_ACC_TRUNC);
    auto attr_d = [&](const char* n, double v) {
      f.createAttribute(n, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(H5S_SCALAR))
          .write(H5::PredType::NATIVE_DOUBLE, &v);
    };
    H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
    f.createAttribute("format", st, H5::DataSpace(H5S_SCALAR)).write(st, std::string("vsl-tse-dataset"));
    attr_d("format_version", 1);
    attr_d("step_s", 60);
    attr_d("history_steps", 2);
    attr_d("horizon_s", 180);
    attr_d("congested_speed_mps", 17.88);
    attr_d("min_speed_drop_mps", 8.94);
    auto ds = [&](const char* n, std::vector<hsize_t> dims, const H5::PredType& t, const void* p) {
      H5::DataSpace sp(static_cast<int>(dims.size()), dims.data());
      f.createDataSet(n, t, sp).write(p, t);
    };
    const double pos[3] = {100, 300, 500};
    const double speed[2 * 2 * 3] = {5, 30, 30, 5, 30, 30, 5, 5, 30, 5, 5, 30};
    const double tod[2] = {25000, 25060};
    const int64_t lab[2 * 3] = {0, 1, 0, label_value, 0, 0};
    const double tgt[2 * 3] = {5, 5, 30, 5, 30, 30};
    const int64_t day[2] = {0, 0};
    ds("/segment_position_m", {3}, H5::PredType::NATIVE_DOUBLE, pos);
    ds("/speed_mps", {2, 2, 3}, H5::PredType::NATIVE_DOUBLE, speed);
    ds("/time_of_day_s", {2}, H5::PredType::NATIVE_DOUBLE, tod);
    ds("/frontier", {2, 3}, H5::PredType::NATIVE_INT64, lab);
    ds("/target_speed_mps", {2, 3}, H5::PredType::NATIVE_DOUBLE, tgt);
    if (with_day) ds("/day", {2}, H5::PredType::NATIVE_INT64, day);
  };
  write(1, true);
  const TseDataset d = ReadTseDataset(path);
  EXPECT_EQ(d.samples(), 2u);
  EXPECT_EQ(d.frontier[3], 1);
  EXPECT_FLOAT_EQ(d.speed(1, 1, 1), 5.0f);
  write(2, true);
  try {
    ReadTseDataset(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'/frontier'"), std::string::npos) << e.what();
  }
  write(1, false);
  try {
    ReadTseDataset(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'/day': missing"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  fs::remove(path);
}

TEST(TseDataset, NotHdf5IsAnInputError) {
  const std::string path = (fs::temp_directory_path() / "vsl_tse_not_h5.h5").string();
  { std::FILE* f = std::fopen(path.c_str(), "w"); std::fputs("hello", f); std::fclose(f); }
  EXPECT_THROW(ReadTseDataset(path), InputError);
  EXPECT_THROW(ReadTseDataset(path + ".missing"), InputError);
  fs::remove(path);
}

}  // namespace
}  // namespace vsl::tse
