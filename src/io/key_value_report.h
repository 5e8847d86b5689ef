// An ordered key=value report, built once and shown two ways: as the text lines a command
// prints (`vsl analyze`) and as structured values (the Python module's dict), so the two
// can never disagree. A line is one key=value field, or a row of several fields printed
// space-separated ("meter_speed_mps=2 meter_flow_veh_per_s=0.8"); rows carry a group
// name for the structured view (a list of rows per group).
#ifndef VSL_SRC_IO_KEY_VALUE_REPORT_H_
#define VSL_SRC_IO_KEY_VALUE_REPORT_H_

#include <string>
#include <vector>

namespace vsl::io {

struct ReportField {
  enum class Kind { kNumber, kInteger, kText, kPair };
  std::string key;
  Kind kind = Kind::kNumber;
  double a = 0.0, b = 0.0;  // kNumber: a; kPair: a,b; kInteger: a (integral)
  int digits = 6;           // %.<digits>g for kNumber and kPair
  std::string text;         // kText

  static ReportField Number(std::string key, double v, int digits = 6);
  static ReportField Integer(std::string key, long v);
  static ReportField Text(std::string key, std::string v);
  static ReportField Pair(std::string key, double a, double b, int digits = 6);
  std::string Format() const;  // "key=value"
};

struct ReportLine {
  std::string group;  // empty: a single field; else the row group's name
  std::vector<ReportField> fields;
};

class KeyValueReport {
 public:
  void Add(ReportField f) { lines_.push_back({"", {std::move(f)}}); }
  void Number(const std::string& key, double v, int digits = 6) {
    Add(ReportField::Number(key, v, digits));
  }
  void Integer(const std::string& key, long v) { Add(ReportField::Integer(key, v)); }
  void Text(const std::string& key, const std::string& v) { Add(ReportField::Text(key, v)); }
  void Row(const std::string& group, std::vector<ReportField> fields) {
    lines_.push_back({group, std::move(fields)});
  }
  const std::vector<ReportLine>& lines() const { return lines_; }
  // One line per entry, each ending in '\n'.
  std::string Format() const;

 private:
  std::vector<ReportLine> lines_;
};

}  // namespace vsl::io

#endif  // VSL_SRC_IO_KEY_VALUE_REPORT_H_
