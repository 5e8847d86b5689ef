#include "src/io/csv.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "src/util/input_error.h"

namespace vsl::io {
namespace {

std::string Trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return s.substr(a, b - a);
}

// Splits one line into fields (RFC 4180 quotes, no embedded line breaks).
std::vector<std::string> SplitLine(const std::string& line, const std::string& where) {
  std::vector<std::string> out;
  std::string cur;
  std::size_t i = 0;
  const std::size_t n = line.size();
  while (true) {
    cur.clear();
    // Leading blanks before a quote are allowed.
    std::size_t j = i;
    while (j < n && (line[j] == ' ' || line[j] == '\t')) ++j;
    if (j < n && line[j] == '"') {
      i = j + 1;
      bool closed = false;
      while (i < n) {
        if (line[i] == '"') {
          if (i + 1 < n && line[i + 1] == '"') {
            cur += '"';
            i += 2;
          } else {
            closed = true;
            ++i;
            break;
          }
        } else {
          cur += line[i++];
        }
      }
      if (!closed) throw InputError(where + ": unterminated quoted field");
      while (i < n && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      if (i < n && line[i] != ',')
        throw InputError(where + ": unexpected text after a quoted field");
      out.push_back(cur);
    } else {
      while (i < n && line[i] != ',') cur += line[i++];
      out.push_back(Trim(cur));
    }
    if (i >= n) break;
    ++i;  // the comma
  }
  return out;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + v[i];
  return s;
}

}  // namespace

CsvDocument CsvDocument::Load(const std::string& path, const std::vector<std::string>& columns,
                              const std::vector<std::string>& optional_columns) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot open for reading");
  std::stringstream ss;
  ss << f.rdbuf();
  if (f.bad()) throw InputError(path + ": read error");
  return Parse(ss.str(), path, columns, optional_columns);
}

CsvDocument CsvDocument::Parse(const std::string& text, const std::string& source_name,
                               const std::vector<std::string>& required,
                               const std::vector<std::string>& optional_columns) {
  CsvDocument d;
  d.source_ = source_name;
  // Required columns first, then the optional ones (caller's indices).
  std::vector<std::string> columns = required;
  columns.insert(columns.end(), optional_columns.begin(), optional_columns.end());
  const std::size_t n_required = required.size();
  d.columns_ = columns;
  bool have_header = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (Trim(line).empty()) continue;
    const std::string where = source_name + ":" + std::to_string(line_no);
    if (line.find('\0') != std::string::npos)
      throw InputError(where + ": NUL byte (not a text CSV file)");
    std::vector<std::string> fields = SplitLine(line, where);
    if (!have_header) {
      have_header = true;
      // Strip a UTF-8 byte order mark from the first header field.
      if (!fields.empty() && fields[0].rfind("\xEF\xBB\xBF", 0) == 0)
        fields[0] = Trim(fields[0].substr(3));
      d.width_ = fields.size();
      d.file_index_.assign(columns.size(), 0);
      std::vector<char> seen(columns.size(), 0);
      std::string problem;
      for (std::size_t k = 0; k < fields.size() && problem.empty(); ++k) {
        std::size_t c = 0;
        while (c < columns.size() && columns[c] != fields[k]) ++c;
        if (c == columns.size()) {
          problem = "unknown column '" + fields[k] + "'";
        } else if (seen[c]) {
          problem = "duplicate column '" + fields[k] + "'";
        } else {
          seen[c] = 1;
          d.file_index_[c] = k;
        }
      }
      for (std::size_t c = 0; c < columns.size() && problem.empty(); ++c) {
        if (seen[c]) continue;
        if (c < n_required) problem = "missing column '" + columns[c] + "'";
        d.file_index_[c] = kAbsent;
      }
      if (!problem.empty())
        throw InputError(where + ": header: " + problem + " (expected columns " + Join(columns) +
                         ", got " + Join(fields) + ")");
      continue;
    }
    if (fields.size() != d.width_) {
      std::ostringstream os;
      os << where << ": row " << d.line_.size() + 1 << ": " << fields.size()
         << " fields, the header has " << d.width_;
      throw InputError(os.str());
    }
    for (auto& f : fields) d.cells_.push_back(std::move(f));
    d.line_.push_back(line_no);
  }
  if (!have_header)
    throw InputError(source_name + ": empty file (expected a header " + Join(columns) + ")");
  return d;
}

bool CsvDocument::Has(std::size_t c) const { return file_index_[c] != kAbsent; }

const std::string& CsvDocument::String(std::size_t r, std::size_t c) const {
  if (!Has(c)) throw std::logic_error("csv: column '" + columns_[c] + "' is absent");
  return cells_[r * width_ + file_index_[c]];
}

std::string CsvDocument::Where(std::size_t r, std::size_t c) const {
  std::ostringstream os;
  os << source_ << ":" << line_[r] << ": row " << r + 1 << ", column '" << columns_[c] << "'";
  return os.str();
}

void CsvDocument::Fail(std::size_t r, std::size_t c, const std::string& what) const {
  throw InputError(Where(r, c) + ": " + what);
}

double CsvDocument::Double(std::size_t r, std::size_t c) const {
  const std::string& s = String(r, c);
  if (s.empty()) Fail(r, c, "empty field (expected a number)");
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size()) Fail(r, c, "not a number: '" + s + "'");
  // Overflow to +-inf is reported as such; underflow to 0 is harmless.
  if (errno == ERANGE && std::isinf(v)) Fail(r, c, "number out of range: '" + s + "'");
  return v;
}

int64_t CsvDocument::Int(std::size_t r, std::size_t c) const {
  const std::string& s = String(r, c);
  if (s.empty()) Fail(r, c, "empty field (expected an integer)");
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (end == s.c_str() + s.size() && errno == 0) return static_cast<int64_t>(v);
  // "2.0" style integral values.
  const double d = Double(r, c);
  if (!(std::isfinite(d) && d == std::floor(d) && std::abs(d) < 9.0e15))
    Fail(r, c, "not an integer: '" + s + "'");
  return static_cast<int64_t>(d);
}

}  // namespace vsl::io
