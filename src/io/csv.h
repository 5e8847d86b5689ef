// A small strict CSV reader for the planner inputs (DESIGN.md section 8: INRIX-like
// segment speeds and vehicle pings). "Strict" means: the header must name exactly the
// expected columns (any order, each once), every data row must have as many fields as the
// header, and a field that does not parse is an error. Every error is a vsl::InputError
// "<file>:<line>: row <r>, column '<name>': <what>" so the command line exits 2 and the
// user can find the cell.
//
// Format: comma separated, one record per line, "\n" or "\r\n" line ends, surrounding
// blanks of a field ignored, blank lines skipped. A field may be double-quoted (RFC 4180;
// "" inside quotes is a literal quote; no line breaks inside quotes). No comment lines.
#ifndef VSL_SRC_IO_CSV_H_
#define VSL_SRC_IO_CSV_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vsl::io {

class CsvDocument {
 public:
  // Reads path; the header must hold exactly `columns` (any order). An unreadable file,
  // an empty file (no header), a wrong header or a row with the wrong number of fields
  // throws vsl::InputError. A header without data rows is valid (rows() == 0).
  // optional_columns may be absent from the header (old files); their index c follows the
  // required columns (columns.size() + k), and Has(c) says whether the file has them.
  static CsvDocument Load(const std::string& path, const std::vector<std::string>& columns,
                          const std::vector<std::string>& optional_columns = {});
  // Same on text; source_name stands for the file name in messages.
  static CsvDocument Parse(const std::string& text, const std::string& source_name,
                           const std::vector<std::string>& columns,
                           const std::vector<std::string>& optional_columns = {});
  bool Has(std::size_t c) const;

  std::size_t rows() const { return line_.size(); }
  const std::string& source_name() const { return source_; }
  // Typed access to data row r (0-based) and expected column c, where c is the position
  // of the column in `columns` as given to Load (not in the file). Errors name the cell.
  const std::string& String(std::size_t r, std::size_t c) const;
  // A decimal/scientific number (strtod syntax; "nan"/"inf" parse and are left to the
  // caller's range checks). Empty or trailing garbage -> InputError.
  double Double(std::size_t r, std::size_t c) const;
  // A decimal integer (an integral value written as "2.0" is accepted).
  int64_t Int(std::size_t r, std::size_t c) const;
  std::size_t line(std::size_t r) const { return line_[r]; }  // 1-based line in the file
  // "<file>:<line>: row <r+1>, column '<name>'" (the prefix of every cell error).
  std::string Where(std::size_t r, std::size_t c) const;
  [[noreturn]] void Fail(std::size_t r, std::size_t c, const std::string& what) const;

 private:
  std::string source_;
  std::vector<std::string> columns_;  // expected names, caller's order
  static constexpr std::size_t kAbsent = static_cast<std::size_t>(-1);
  std::vector<std::size_t> file_index_;  // columns_[c] is field file_index_[c] of a row
  std::size_t width_ = 0;                // fields per row
  std::vector<std::string> cells_;       // rows() x width_, file order
  std::vector<std::size_t> line_;        // per data row
};

}  // namespace vsl::io

#endif  // VSL_SRC_IO_CSV_H_
