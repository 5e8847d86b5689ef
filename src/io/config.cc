#include "src/io/config.h"

#include <toml++/toml.h>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "src/util/input_error.h"

namespace vsl::io {
namespace {

const toml::table* AsTable(const void* p) { return static_cast<const toml::table*>(p); }
const toml::node* AsNode(const void* p) { return static_cast<const toml::node*>(p); }

std::string LineOf(const toml::node& n) {
  const auto& src = n.source();
  if (src.begin.line == 0) return "";
  return std::to_string(src.begin.line);
}

std::string TypeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table:
      return "table";
    case toml::node_type::array:
      return "array";
    case toml::node_type::string:
      return "string";
    case toml::node_type::integer:
      return "integer";
    case toml::node_type::floating_point:
      return "float";
    case toml::node_type::boolean:
      return "boolean";
    default:
      return "date/time";
  }
}

// Splits "a.b.c" into parts; rejects empty parts.
std::vector<std::string> SplitDotted(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == '.') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  for (const auto& p : out)
    if (p.empty()) throw InputError("--set '" + s + "': empty key component");
  return out;
}

}  // namespace

struct Config::Impl {
  toml::table table;
};

Config::Config() : impl_(std::make_unique<Impl>()) {}
Config::Config(Config&&) noexcept = default;
Config& Config::operator=(Config&&) noexcept = default;
Config::~Config() = default;

Config Config::LoadFile(const std::string& path, const std::vector<std::string>& overrides) {
  // A directory opens as an ifstream on Linux and then reads as empty (which would parse as
  // an empty, valid TOML document), so it is rejected explicitly.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path + ": cannot read config file (is a directory)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot read config file");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path + ": cannot read config file (read error)");
  return FromString(ss.str(), path, overrides);
}

Config Config::FromString(const std::string& text, const std::string& source_name,
                          const std::vector<std::string>& overrides) {
  Config c;
  c.source_ = source_name;
  try {
    c.impl_->table = toml::parse(std::string_view(text), std::string_view(source_name));
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << source_name << ":" << e.source().begin.line << ": not valid TOML: " << e.description();
    throw InputError(os.str());
  }
  for (const std::string& ov : overrides) {
    const auto eq = ov.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError("--set '" + ov + "': expected dotted.key=value");
    const std::string key = ov.substr(0, eq);
    const std::string value = ov.substr(eq + 1);
    const auto parts = SplitDotted(key);
    toml::table* t = &c.impl_->table;
    std::string prefix;
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      prefix += (i ? "." : "") + parts[i];
      // "zone[1]" addresses an element of an array of tables ([[road.zone]]), spelled as
      // ConfigTable::Path() spells it.
      std::string name = parts[i];
      long index = -1;
      if (const auto lb = name.find('['); lb != std::string::npos) {
        char* end = nullptr;
        const std::string digits = name.substr(lb + 1);
        index = std::strtol(digits.c_str(), &end, 10);
        if (lb == 0 || digits.empty() || !std::isdigit(static_cast<unsigned char>(digits[0])) ||
            std::string(end) != "]")
          throw InputError("--set '" + ov + "': bad index in '" + parts[i] + "'");
        name = name.substr(0, lb);
        toml::node* arr = t->get(name);
        if (arr == nullptr || !arr->is_array_of_tables())
          throw InputError("--set '" + ov + "': '" + name + "' is not an array of tables");
        if (index >= static_cast<long>(arr->as_array()->size()))
          throw InputError("--set '" + ov + "': '" + name + "' has " +
                           std::to_string(arr->as_array()->size()) + " entries");
        t = (*arr->as_array())[static_cast<size_t>(index)].as_table();
        continue;
      }
      toml::node* n = t->get(parts[i]);
      if (n == nullptr) {
        // A table that only exists because of --set: errors about it must say "--set",
        // not point into the file.
        t->insert(parts[i], toml::table{});
        n = t->get(parts[i]);
        c.overridden_.insert(prefix);
      }
      if (!n->is_table()) throw InputError("--set '" + ov + "': '" + parts[i] + "' is not a table");
      t = n->as_table();
    }
    // The value is parsed as TOML so numbers, booleans and arrays keep their type; a bare
    // word that is not valid TOML is taken as a string.
    toml::table parsed;
    try {
      parsed = toml::parse(std::string_view("v = " + value), std::string_view("--set"));
    } catch (const toml::parse_error&) {
      parsed = toml::table{};
      parsed.insert("v", value);
    }
    // "k=1\nw=2" parses, but is not one value.
    if (parsed.size() != 1 || parsed.get("v") == nullptr)
      throw InputError("--set '" + ov + "': value is not a single TOML value");
    if (parts.back().find('[') != std::string::npos)
      throw InputError("--set '" + ov + "': set a whole array (key=[...]), not one element");
    t->insert_or_assign(parts.back(), *parsed.get("v"));
    c.overridden_.insert(key);
  }
  return c;
}

ConfigTable Config::root() const { return ConfigTable(this, &impl_->table, ""); }

void Config::CheckAllKeysUsed() const {
  // Depth-first walk; the first unread leaf or table is reported.
  std::function<void(const toml::table&, const std::string&)> walk =
      [&](const toml::table& t, const std::string& prefix) {
        for (const auto& [k, v] : t) {
          const std::string path =
              prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
          if (prefix.empty() && ignored_.count(path)) continue;
          if (!used_.count(path)) {
            std::string where = overridden_.count(path) ? "--set" : source_;
            const std::string line = LineOf(v);
            if (!overridden_.count(path) && !line.empty()) where += ":" + line;
            throw InputError(where + ": key '" + path + "': unknown key");
          }
          if (v.is_table()) walk(*v.as_table(), path);
          if (v.is_array_of_tables()) {
            const auto& arr = *v.as_array();
            for (size_t i = 0; i < arr.size(); ++i)
              walk(*arr[i].as_table(), path + "[" + std::to_string(i) + "]");
          }
        }
      };
  walk(impl_->table, "");
}

std::string Config::ToToml() const {
  std::ostringstream os;
  os << toml::toml_formatter(impl_->table);
  return os.str();
}

std::string Config::TablesToToml(const std::vector<std::string>& tables,
                                 const std::vector<std::string>& drop_keys) const {
  std::ostringstream os;
  for (const std::string& name : tables) {
    const toml::table* t = impl_->table[name].as_table();
    if (t == nullptr) continue;
    toml::table copy = *t;
    for (const std::string& d : drop_keys)
      if (d.size() > name.size() + 1 && d.compare(0, name.size() + 1, name + ".") == 0)
        copy.erase(d.substr(name.size() + 1));
    toml::table one;
    one.insert(name, std::move(copy));
    os << toml::toml_formatter(one) << "\n\n";
  }
  return os.str();
}

std::string Config::WhereKey(const std::string& dotted) const {
  if (IsOverride(dotted)) return "--set";
  // Walk "a.b[2].c": tables, and entries of arrays of tables; remember the deepest line.
  std::string line;
  const toml::node* n = &impl_->table;
  std::string part;
  std::stringstream ss(dotted);
  while (n != nullptr && std::getline(ss, part, '.')) {
    const toml::table* t = n->as_table();
    if (t == nullptr) break;
    std::size_t index = 0;
    bool indexed = false;
    const std::size_t lb = part.find('[');
    if (lb != std::string::npos && part.back() == ']') {
      index = static_cast<std::size_t>(std::strtoull(part.c_str() + lb + 1, nullptr, 10));
      indexed = true;
      part = part.substr(0, lb);
    }
    n = t->get(part);
    if (n != nullptr && indexed) {
      const toml::array* a = n->as_array();
      n = a != nullptr && index < a->size() ? a->get(index) : nullptr;
    }
    if (n != nullptr && !LineOf(*n).empty()) line = LineOf(*n);
  }
  return line.empty() ? source_ : source_ + ":" + line;
}

void Config::FailKey(const std::string& dotted, const std::string& message) const {
  throw InputError(WhereKey(dotted) + ": key '" + dotted + "': " + message);
}

// ---------------------------------------------------------------------------------------

std::string ConfigTable::Path(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string ConfigTable::Where(const std::string& key) const {
  const std::string p = Path(key);
  if (config_->IsOverride(p)) return "--set";
  const toml::node* n = AsTable(table_)->get(key);
  std::string w = config_->source_name();
  if (n != nullptr) {
    const std::string line = LineOf(*n);
    if (!line.empty()) w += ":" + line;
  } else {
    const std::string line = LineOf(*AsTable(table_));
    if (!line.empty() && !path_.empty()) w += ":" + line;
  }
  return w;
}

void ConfigTable::Fail(const std::string& key, const std::string& message) const {
  throw InputError(Where(key) + ": key '" + Path(key) + "': " + message);
}

int ConfigTable::GetInt32(const std::string& key, int def) const {
  const int64_t v = GetInt(key, def);
  if (v < -1000000000 || v > 1000000000)
    Fail(key, "value " + std::to_string(v) + " out of range [-1e9, 1e9]");
  return static_cast<int>(v);
}

bool ConfigTable::Has(const std::string& key) const { return AsTable(table_)->get(key) != nullptr; }

const void* ConfigTable::Node(const std::string& key) const {
  const toml::node* n = AsTable(table_)->get(key);
  if (n != nullptr) config_->MarkUsed(Path(key));
  return n;
}

double ConfigTable::GetDouble(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) Fail(key, "missing required key (a number)");
  double v;
  if (auto d = n->value_exact<double>())
    v = *d;
  else if (auto i = n->value_exact<int64_t>())
    v = static_cast<double>(*i);
  else
    Fail(key, "expected a number, got " + TypeName(*n));
  if (!std::isfinite(v)) Fail(key, "value must be finite");
  return v;
}
double ConfigTable::GetDouble(const std::string& key, double def) const {
  return Has(key) ? GetDouble(key) : def;
}

int64_t ConfigTable::GetInt(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) Fail(key, "missing required key (an integer)");
  if (auto i = n->value_exact<int64_t>()) return *i;
  Fail(key, "expected an integer, got " + TypeName(*n));
}
int64_t ConfigTable::GetInt(const std::string& key, int64_t def) const {
  return Has(key) ? GetInt(key) : def;
}

bool ConfigTable::GetBool(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) Fail(key, "missing required key (true or false)");
  if (auto b = n->value_exact<bool>()) return *b;
  Fail(key, "expected true or false, got " + TypeName(*n));
}
bool ConfigTable::GetBool(const std::string& key, bool def) const {
  return Has(key) ? GetBool(key) : def;
}

std::string ConfigTable::GetString(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) Fail(key, "missing required key (a string)");
  if (auto s = n->value_exact<std::string>()) return *s;
  Fail(key, "expected a string, got " + TypeName(*n));
}
std::string ConfigTable::GetString(const std::string& key, const std::string& def) const {
  return Has(key) ? GetString(key) : def;
}

std::vector<double> ConfigTable::GetDoubleArray(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) Fail(key, "missing required key (an array of numbers)");
  const toml::array* a = n->as_array();
  if (a == nullptr) Fail(key, "expected an array of numbers, got " + TypeName(*n));
  std::vector<double> out;
  for (const auto& e : *a) {
    if (auto d = e.value_exact<double>())
      out.push_back(*d);
    else if (auto i = e.value_exact<int64_t>())
      out.push_back(static_cast<double>(*i));
    else
      Fail(key, "expected an array of numbers, found a " + TypeName(e) + " element");
    if (!std::isfinite(out.back())) Fail(key, "array elements must be finite");
  }
  return out;
}
std::vector<double> ConfigTable::GetDoubleArray(const std::string& key,
                                                const std::vector<double>& def) const {
  return Has(key) ? GetDoubleArray(key) : def;
}

std::optional<ConfigTable> ConfigTable::GetTable(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  if (n == nullptr) return std::nullopt;
  if (!n->is_table()) Fail(key, "expected a table, got " + TypeName(*n));
  return ConfigTable(config_, n->as_table(), Path(key));
}

std::vector<ConfigTable> ConfigTable::GetTableArray(const std::string& key) const {
  const toml::node* n = AsNode(Node(key));
  std::vector<ConfigTable> out;
  if (n == nullptr) return out;
  // toml++ does not count an empty array as an array of tables; "av = []" means none.
  if (const toml::array* a = n->as_array(); a != nullptr && a->empty()) return out;
  if (!n->is_array_of_tables()) Fail(key, "expected an array of tables ([[" + Path(key) + "]])");
  const auto& arr = *n->as_array();
  for (size_t i = 0; i < arr.size(); ++i) {
    const std::string p = Path(key) + "[" + std::to_string(i) + "]";
    config_->MarkUsed(p);
    out.push_back(ConfigTable(config_, arr[i].as_table(), p));
  }
  return out;
}

double ConfigTable::CheckRange(const std::string& key, double value, double lo, double hi) const {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream os;
    os << "value " << value << " out of range [" << lo << ", " << hi << "]";
    Fail(key, os.str());
  }
  return value;
}
double ConfigTable::CheckRangeOpen(const std::string& key, double value, double lo,
                                   double hi) const {
  if (!(value > lo && value < hi)) {
    std::ostringstream os;
    os << "value " << value << " out of range (" << lo << ", " << hi << ")";
    Fail(key, os.str());
  }
  return value;
}

}  // namespace vsl::io
