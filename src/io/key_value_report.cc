// KeyValueReport (key_value_report.h): numbers as printf's %.<digits>g, the format the
// commands always printed.
#include "src/io/key_value_report.h"

#include <cstdio>
#include <utility>

namespace vsl::io {
namespace {

std::string G(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
  return buf;
}

}  // namespace

ReportField ReportField::Number(std::string key, double v, int digits) {
  ReportField f;
  f.key = std::move(key);
  f.a = v;
  f.digits = digits;
  return f;
}

ReportField ReportField::Integer(std::string key, long v) {
  ReportField f;
  f.key = std::move(key);
  f.kind = Kind::kInteger;
  f.a = static_cast<double>(v);
  return f;
}

ReportField ReportField::Text(std::string key, std::string v) {
  ReportField f;
  f.key = std::move(key);
  f.kind = Kind::kText;
  f.text = std::move(v);
  return f;
}

ReportField ReportField::Pair(std::string key, double a, double b, int digits) {
  ReportField f = Number(std::move(key), a, digits);
  f.kind = Kind::kPair;
  f.b = b;
  return f;
}

std::string ReportField::Format() const {
  switch (kind) {
    case Kind::kInteger:
      return key + "=" + std::to_string(static_cast<long>(a));
    case Kind::kText:
      return key + "=" + text;
    case Kind::kPair:
      return key + "=" + G(a, digits) + "," + G(b, digits);
    case Kind::kNumber:
      break;
  }
  return key + "=" + G(a, digits);
}

std::string KeyValueReport::Format() const {
  std::string s;
  for (const ReportLine& line : lines_) {
    for (size_t k = 0; k < line.fields.size(); ++k) {
      if (k > 0) s += ' ';
      s += line.fields[k].Format();
    }
    s += '\n';
  }
  return s;
}

}  // namespace vsl::io
