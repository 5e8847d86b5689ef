#include "src/io/hdf5_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "src/util/atomic_file.h"

namespace vsl::io {
namespace {

std::string TempName(const std::string& stem) {
  return ::testing::TempDir() + "/hdf5_test_" + std::to_string(::getpid()) + "_" + stem;
}

bool Exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

TEST(Hdf5IoTest, DatasetsAndAttributesRoundTripExactly) {
  const std::string path = TempName("roundtrip.h5");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> v1 = {0.1, 1.0 / 3.0, -2.5e-300, 1e300, nan};
  const std::vector<double> v2 = {1, 2, 3, 4, 5, 6};
  const std::string long_text(200000, 'x');  // beyond the 64 KiB compact attribute limit
  {
    H5File f = H5File::Create(path);
    f.WriteDataset1D("/a", v1, "m");
    f.WriteDataset2D("/g/h/b", v2, 2, 3, "veh/m");
    f.WriteDataset2D("/empty", {}, 4, 0, "m");
    f.WriteInt64Dataset1D("/ids", {1, -2, 1LL << 40}, "");
    f.WriteStringAttr("/", "config", "[road]\nlength_m = 1.0\n");
    f.WriteStringAttr("/", "long", long_text);
    f.WriteStringAttr("/g", "note", "ünïcode");
    f.WriteDoubleAttr("/a", "scale", 0.125);
    f.WriteStringAttr("/", "config", "replaced");  // rewriting an attribute replaces it
    f.Close();
  }
  H5File f = H5File::Open(path);
  H5Dataset a = f.ReadDataset("/a");
  ASSERT_EQ(a.dims, std::vector<size_t>{5});
  for (int i = 0; i < 4; ++i) EXPECT_EQ(a.data[i], v1[i]);  // bit-exact
  EXPECT_TRUE(std::isnan(a.data[4]));
  H5Dataset b = f.ReadDataset("g/h/b");
  EXPECT_EQ(b.dims, (std::vector<size_t>{2, 3}));
  EXPECT_EQ(b.data, v2);
  H5Dataset e = f.ReadDataset("/empty");
  EXPECT_EQ(e.dims, (std::vector<size_t>{4, 0}));
  EXPECT_TRUE(e.data.empty());
  EXPECT_EQ(f.ReadDataset("/ids").data, (std::vector<double>{1, -2, double(1LL << 40)}));
  EXPECT_EQ(f.ReadStringAttr("/a", "unit"), "m");
  EXPECT_EQ(f.ReadStringAttr("/g/h/b", "unit"), "veh/m");
  EXPECT_EQ(f.ReadStringAttr("/", "config"), "replaced");
  EXPECT_EQ(f.ReadStringAttr("/", "long"), long_text);
  EXPECT_EQ(f.ReadStringAttr("/g", "note"), "ünïcode");
  EXPECT_EQ(f.ReadDoubleAttr("/a", "scale"), 0.125);
  EXPECT_TRUE(f.Exists("/g/h"));
  EXPECT_TRUE(f.Exists("/g/h/b"));
  EXPECT_FALSE(f.Exists("/g/x/y"));
  f.Close();
  std::remove(path.c_str());
}

TEST(Hdf5IoTest, TableRoundTrip) {
  const std::string path = TempName("table.h5");
  H5Table t;
  t.columns = {"episode", "throughput_veh_per_h", "delay_s"};
  t.rows = {{0, 1800.5, 12.25}, {1, 1900.0, 3.0}};
  {
    H5File f = H5File::Create(path);
    f.CreateGroup("/summary_group");
    f.WriteTable("/summary_group/summary", t);
    f.Close();
  }
  H5Table r = H5File::Open(path).ReadTable("/summary_group/summary");
  EXPECT_EQ(r.columns, t.columns);
  EXPECT_EQ(r.rows, t.rows);
  std::remove(path.c_str());
}

TEST(Hdf5IoTest, ErrorsAreStdExceptionsNamingFileAndObject) {
  const std::string path = TempName("errors.h5");
  H5File f = H5File::Create(path);
  f.WriteDataset1D("/a", {1.0}, "");
  try {
    f.WriteDataset1D("/a", {2.0}, "");
    FAIL() << "duplicate dataset accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(path));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("/a"));
  }
  EXPECT_THROW(f.WriteDataset2D("/b", {1.0, 2.0}, 3, 1, ""), std::invalid_argument);
  EXPECT_THROW(f.ReadDataset("/missing"), std::runtime_error);
  EXPECT_THROW(f.ReadStringAttr("/a", "nope"), std::runtime_error);
  EXPECT_THROW(f.WriteStringAttr("/missing", "k", "v"), std::runtime_error);
  f.Close();
  EXPECT_THROW(f.Close(), std::runtime_error);
  EXPECT_THROW(H5File::Open(TempName("does_not_exist.h5")), std::runtime_error);
  EXPECT_THROW(H5File::Create("/nonexistent_dir_vsl/x.h5"), std::runtime_error);
  std::remove(path.c_str());
}

model::RoadModel TinyModel() {
  model::RoadModel m;
  m.cells = 3;
  m.length_m = 30.0;
  m.dx = 10.0;
  m.rho_max = 0.4;
  m.gamma = {30.0, 30.0, 20.0};
  return m;
}

TEST(Hdf5IoTest, FieldRecordLayoutInGroupsAndRoot) {
  const model::RoadModel m = TinyModel();
  model::RoadData d;
  d.rho = {0.1, 0.2, 0.4};
  d.gamma = {30.0, 30.0, 10.0};  // dynamic zone lowered the last cell
  model::AvState av0, av1;
  av0.position_m = 12.5;
  av0.speed_mps = 9.0;
  av0.id = 0;
  av1.position_m = 31.0;
  av1.on_road = false;
  av1.id = 1;
  d.avs = {av1, av0};  // column follows id, not order
  FieldRecord r;
  r.Init(m, 2);
  EXPECT_EQ(r.x, (std::vector<double>{5.0, 15.0, 25.0}));
  d.t = 0.0;
  r.Append(m, d);
  d.t = 1.5;
  d.cum_inflow_veh = 2.0;
  d.cum_outflow_veh = 1.0;
  d.queue_veh = 0.5;
  r.Append(m, d);
  ASSERT_EQ(r.frames(), 2);
  EXPECT_DOUBLE_EQ(r.speed[1], 30.0 * (1.0 - 0.2 / 0.4));
  EXPECT_DOUBLE_EQ(r.speed[2], 0.0);

  const std::string path = TempName("fields.h5");
  {
    util::AtomicOutput out(path);
    H5File f = H5File::Create(out.temp_path());
    WriteRootAttributes(f, "[sim]\nt_final_s = 1.5\n");
    WriteFieldRecord(f, "/", r);
    WriteFieldRecord(f, "/episode_0", r);
    f.WriteDataset2D("/episode_0/target_speed", std::vector<double>(6, 9.0), 2, 3, "m/s");
    f.Close();
    out.Commit();
  }
  H5File f = H5File::Open(path);
  EXPECT_EQ(f.ReadStringAttr("/", "vsl_version"), VSL_VERSION);
  EXPECT_EQ(f.ReadStringAttr("/", "config"), "[sim]\nt_final_s = 1.5\n");
  EXPECT_EQ(f.ReadStringAttr("/", "units"), kUnitsAttr);
  EXPECT_EQ(f.ReadDataset("/density").dims, (std::vector<size_t>{2, 3}));
  EXPECT_EQ(f.ReadDataset("/av/position").dims, (std::vector<size_t>{2, 2}));
  EXPECT_EQ(f.ReadDataset("/counts/queue").dims, std::vector<size_t>{2});
  EXPECT_EQ(f.ReadStringAttr("/speed", "unit"), "m/s");
  EXPECT_EQ(f.ReadStringAttr("/counts/inflow", "unit"), "veh");
  for (const std::string g : {"/", "/episode_0"}) {
    const FieldRecord b = ReadFieldRecord(f, g);
    EXPECT_EQ(b.cells, 3);
    EXPECT_EQ(b.avs, 2);
    EXPECT_EQ(b.x, r.x);
    EXPECT_EQ(b.t, (std::vector<double>{0.0, 1.5}));
    EXPECT_EQ(b.density, r.density);
    EXPECT_EQ(b.speed, r.speed);
    EXPECT_EQ(b.av_position[0], 12.5);
    EXPECT_TRUE(std::isnan(b.av_position[1]));
    EXPECT_EQ(b.av_speed[0], 9.0);
    EXPECT_TRUE(std::isnan(b.av_speed[1]));
    EXPECT_EQ(b.inflow, (std::vector<double>{0.0, 2.0}));
    EXPECT_EQ(b.outflow, (std::vector<double>{0.0, 1.0}));
    EXPECT_EQ(b.queue, (std::vector<double>{0.0, 0.5}));
  }
  EXPECT_EQ(f.ReadDataset("/episode_0/target_speed").dims, (std::vector<size_t>{2, 3}));
  f.Close();
  std::remove(path.c_str());
}

TEST(Hdf5IoTest, FailedWriteLeavesNoFile) {
  const std::string path = TempName("failed.h5");
  std::string temp;
  try {
    util::AtomicOutput out(path);
    temp = out.temp_path();
    H5File f = H5File::Create(out.temp_path());
    f.WriteDataset1D("/x", {1.0}, "m");
    f.WriteDataset1D("/x", {1.0}, "m");  // throws: duplicate
    f.Close();
    out.Commit();
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(Exists(path));
  EXPECT_FALSE(Exists(temp));
}

}  // namespace
}  // namespace vsl::io
