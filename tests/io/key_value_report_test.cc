// KeyValueReport: the text lines `vsl analyze` prints and the structure behind them.
#include "src/io/key_value_report.h"

#include <gtest/gtest.h>

namespace vsl::io {
namespace {

TEST(KeyValueReport, FormatsEveryKindAsPrintfDid) {
  KeyValueReport r;
  r.Text("config", "configs/default.toml");
  r.Number("q_veh_per_s", 1.0 / 3.0);
  r.Number("gain_pct", 12.345678, 4);
  r.Integer("controllable", 1);
  r.Add(ReportField::Pair("range_mps", 2.0, 13.5));
  r.Row("table", {ReportField::Number("w", 0.0), ReportField::Number("q", 1e-7)});
  EXPECT_EQ(r.Format(),
            "config=configs/default.toml\nq_veh_per_s=0.333333\ngain_pct=12.35\n"
            "controllable=1\nrange_mps=2,13.5\nw=0 q=1e-07\n");
  ASSERT_EQ(r.lines().size(), 6u);
  EXPECT_EQ(r.lines()[5].group, "table");
  EXPECT_EQ(r.lines()[5].fields[1].key, "q");
  EXPECT_TRUE(r.lines()[0].group.empty());
  EXPECT_EQ(r.lines()[3].fields[0].kind, ReportField::Kind::kInteger);
}

TEST(KeyValueReport, EmptyReportIsEmptyText) { EXPECT_EQ(KeyValueReport().Format(), ""); }

}  // namespace
}  // namespace vsl::io
