// One way to read a config table into an options struct (issue 28): the struct lists its
// keys once, beside its fields, each bound to its field with the field's bound:
//
//   template <class Self, class F>
//   static void Fields(Self& o, F& f) {
//     f("epochs", o.epochs, io::InRange(1, 100000));
//     f("learning_rate", o.learning_rate, io::FiniteAbove(0.0));
//     f.Check("heads", o.heads >= 1 && o.d_model % o.heads == 0, "must be ... ");
//   }
//
// io::ReadFields(table, o) reads every key present into its field (an absent key keeps the
// field's default; a wrong type is the table's error, naming file, key and line);
// io::CheckFields(prefix, o) checks each bound and Check in list order and throws the first
// failure as vsl::KeyError("<prefix>.<key>", "<message>"), the form of every Validate()
// (io::WithKeyLocations adds the file and line). Both walk the same list, so a key is
// named once and reading and checking cannot drift apart.
//
// Beside the plain fields a list may hold (the reader acts on them, the checker passes):
//   f.Choice("law", o.kind, {Kind::kA, Kind::kB}, KindName);  // a name of a closed set
//   f.Array("gaps_m", o.gaps, "needs 3 values (bands 1, 2, 3)");  // a fixed-size array
//   f.IntInRange("lanes", o.lanes, 1, 8);   // refused when read ("value 9 out of range")
//   f.Table("gap_opener", o.gap_opener, GapOpenerKeys{});  // a sub-table, its own list
//   f.Parsed("mode", o.mode, ReadMode);  // o.mode = ReadMode(table, "mode", o.mode): a
//                                         // rule or a message of its own
// and io::ReadTable(parent, "zone", o, ZoneKeys{}) reads one table of a parent through a
// key list that is not the struct's own (a struct that lives on another floor, or a table
// whose keys are fields of an enclosing struct).
#ifndef VSL_SRC_IO_CONFIG_FIELDS_H_
#define VSL_SRC_IO_CONFIG_FIELDS_H_

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <type_traits>
#include <vector>

#include "src/io/config.h"
#include "src/util/input_error.h"

namespace vsl::io {

// The values a field may take, with the message that says so when it does not.
struct Bound {
  bool any = true;  // no bound
  double lo = 0.0, hi = 0.0;
  bool has_lo = false, has_hi = false;
  bool lo_open = false, hi_open = false;
  bool finite = false;  // NaN and +-inf are refused (a range refuses NaN anyway)
  std::string message;  // "must be in [1, 1024]"
  bool Holds(double v) const;
};

Bound Unbounded();
// Integers: "must be in [lo, hi]" (closed).
Bound InRange(double lo, double hi);
// Reals: "must lie in [lo, hi)" with the brackets as given ('[' or '(', ']' or ')').
Bound LiesIn(char open, double lo, double hi, char close);
// "must be > x" / "must be >= x" (finite values only).
Bound Above(double x);
Bound AtLeast(double x);
// "must be finite and > x".
Bound FiniteAbove(double x);

namespace internal {

// "\"a\"", "\"a\" or \"b\"", "\"a\", \"b\" or \"c\"": the names of a Choice, as its
// error lists them.
std::string NameList(const std::vector<std::string>& names);

class FieldReader {
 public:
  explicit FieldReader(const ConfigTable& t) : t_(t) {}
  void operator()(const char* key, int& v, const Bound& = Bound{}) { v = t_.GetInt32(key, v); }
  void operator()(const char* key, int64_t& v, const Bound& = Bound{}) { v = t_.GetInt(key, v); }
  // A seed or count that must not be negative: read as an integer, refused below 0 here
  // (with the key's location), since the field cannot hold it.
  void operator()(const char* key, uint64_t& v, const Bound& = Bound{}) {
    const int64_t x = t_.GetInt(key, static_cast<int64_t>(v));
    if (x < 0) t_.Fail(key, "must be >= 0");
    v = static_cast<uint64_t>(x);
  }
  void operator()(const char* key, double& v, const Bound& = Bound{}) { v = t_.GetDouble(key, v); }
  void operator()(const char* key, bool& v, const Bound& = Bound{}) { v = t_.GetBool(key, v); }
  void operator()(const char* key, std::string& v, const Bound& = Bound{}) {
    v = t_.GetString(key, v);
  }
  void operator()(const char* key, std::vector<double>& v, const Bound& = Bound{}) {
    v = t_.GetDoubleArray(key, v);
  }
  void Check(const char*, bool, const std::string&) {}

  // One of `values`, spelled name(value) in the config: "expected <names>, got \"<s>\"".
  template <class T, class Name>
  void Choice(const char* key, T& v, std::initializer_list<T> values, Name name) {
    const std::string s = t_.GetString(key, name(v));
    std::vector<std::string> names;
    for (const T& x : values) {
      if (s == name(x)) {
        v = x;
        return;
      }
      names.emplace_back(name(x));
    }
    t_.Fail(key, "expected " + NameList(names) + ", got \"" + s + "\"");
  }
  // Exactly N numbers: "<needs>, got <n><tail>" otherwise.
  template <std::size_t N>
  void Array(const char* key, std::array<double, N>& v, const char* needs, const char* tail = "") {
    if (!t_.Has(key)) return;
    const std::vector<double> x = t_.GetDoubleArray(key);
    if (x.size() != N)
      t_.Fail(key, std::string(needs) + ", got " + std::to_string(x.size()) + tail);
    std::copy(x.begin(), x.end(), v.begin());
  }
  // An integer refused outside [lo, hi] where it is read (ConfigTable::CheckRange's message).
  void IntInRange(const char* key, int& v, int lo, int hi) {
    v = static_cast<int>(t_.CheckRange(key, static_cast<double>(t_.GetInt(key, v)), lo, hi));
  }
  // v = read(table, key, v): a key with a rule or a message of its own.
  template <class T, class Read>
  void Parsed(const char* key, T& v, Read read) {
    v = read(t_, key, v);
  }
  // The sub-table `key` (when present) through Keys::Fields.
  template <class O, class Keys>
  void Table(const char* key, O& o, Keys) {
    if (auto sub = t_.GetTable(key)) {
      FieldReader r(*sub);
      Keys::Fields(o, r);
    }
  }

 private:
  const ConfigTable& t_;
};

class FieldChecker {
 public:
  explicit FieldChecker(std::string prefix) : prefix_(std::move(prefix)) {}
  template <class T>
  void operator()(const char* key, const T& v, const Bound& b = Bound{}) {
    if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
      if (!b.any && !b.Holds(static_cast<double>(v))) Fail(key, b.message);
    }
  }
  void Check(const char* key, bool ok, const std::string& message) {
    if (!ok) Fail(key, message);
  }
  // What the reader refuses cannot be in the field; a sub-table is checked by its own
  // Validate.
  template <class T, class Name>
  void Choice(const char*, const T&, std::initializer_list<T>, Name) {}
  template <std::size_t N>
  void Array(const char*, const std::array<double, N>&, const char*, const char* = "") {}
  void IntInRange(const char*, int, int, int) {}
  template <class T, class Read>
  void Parsed(const char*, const T&, Read) {}
  template <class O, class Keys>
  void Table(const char*, const O&, Keys) {}

 private:
  [[noreturn]] void Fail(const char* key, const std::string& message) const {
    throw KeyError(prefix_.empty() ? std::string(key) : prefix_ + "." + key, message);
  }
  std::string prefix_;
};

}  // namespace internal

// Reads the keys of O::Fields present in t into o.
template <class O>
void ReadFields(const ConfigTable& t, O& o) {
  internal::FieldReader r(t);
  O::Fields(o, r);
}

// Checks the bounds and checks of O::Fields; KeyError "<prefix>.<key>" on the first failure.
template <class O>
void CheckFields(const std::string& prefix, const O& o) {
  internal::FieldChecker c(prefix);
  O::Fields(o, c);
}

// Reads the keys of Keys::Fields present in t into o (a key list that is not O's own).
template <class O, class Keys>
void ReadFields(const ConfigTable& t, O& o, Keys) {
  internal::FieldReader r(t);
  Keys::Fields(o, r);
}

// Reads the table `name` of parent (when present) into o through Keys::Fields.
template <class O, class Keys>
void ReadTable(const ConfigTable& parent, const char* name, O& o, Keys) {
  if (auto t = parent.GetTable(name)) ReadFields(*t, o, Keys{});
}

}  // namespace vsl::io

#endif  // VSL_SRC_IO_CONFIG_FIELDS_H_
