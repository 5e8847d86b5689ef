// TOML configuration with strict key checking (DESIGN.md sections 4-5).
// Every key a component reads is recorded; CheckAllKeysUsed() then rejects any key nobody
// read ("unknown key"), naming the file and line. All errors are vsl::InputError with
// "<file>:<line>: key '<dotted.key>': <what>" so the command line can exit 2.
#ifndef VSL_SRC_IO_CONFIG_H_
#define VSL_SRC_IO_CONFIG_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace vsl::io {

class Config;

// A view of one TOML table inside a Config. Cheap to copy; valid while the Config lives.
class ConfigTable {
 public:
  bool Has(const std::string& key) const;
  // Typed getters. Without a default the key is required. An integer is accepted where a
  // double is expected. Bounds are inclusive unless named *_open.
  double GetDouble(const std::string& key) const;
  double GetDouble(const std::string& key, double def) const;
  int64_t GetInt(const std::string& key) const;
  int64_t GetInt(const std::string& key, int64_t def) const;
  // An integer that fits an int (|v| <= 1e9); an error naming the key otherwise.
  int GetInt32(const std::string& key, int def) const;
  bool GetBool(const std::string& key) const;
  bool GetBool(const std::string& key, bool def) const;
  std::string GetString(const std::string& key) const;
  std::string GetString(const std::string& key, const std::string& def) const;
  std::vector<double> GetDoubleArray(const std::string& key) const;
  std::vector<double> GetDoubleArray(const std::string& key, const std::vector<double>& def) const;
  // Sub-table (missing -> std::nullopt) and arrays of tables ([[road.zone]]).
  std::optional<ConfigTable> GetTable(const std::string& key) const;
  std::vector<ConfigTable> GetTableArray(const std::string& key) const;

  // Range checks that name key, value and line. Return the value for chaining.
  double CheckRange(const std::string& key, double value, double lo, double hi) const;
  double CheckRangeOpen(const std::string& key, double value, double lo, double hi) const;
  // Throws InputError "<where>: key '<path>.<key>': <message>".
  [[noreturn]] void Fail(const std::string& key, const std::string& message) const;
  std::string Path(const std::string& key) const;   // dotted path of key
  std::string Where(const std::string& key) const;  // "file:line" (or "--set" / file)
  const Config& config() const { return *config_; }

 private:
  friend class Config;
  // table is a const toml::table* (kept opaque so this header stays light).
  ConfigTable(const Config* config, const void* table, std::string path)
      : config_(config), table_(table), path_(std::move(path)) {}
  const void* Node(const std::string& key) const;  // a const toml::node*; marks key used
  const Config* config_;
  const void* table_;
  std::string path_;
};

class Config {
 public:
  // Parses a file, then applies "--set dotted.key=value" overrides (value parsed as a TOML
  // value; bare words are taken as strings; "road.zone[1].end_m=..." addresses an entry of
  // an array of tables). Throws InputError on unreadable/invalid files and bad overrides.
  // ConfigTables keep a pointer to their Config: take root() after the Config is in place.
  static Config LoadFile(const std::string& path, const std::vector<std::string>& overrides = {});
  static Config FromString(const std::string& text, const std::string& source_name,
                           const std::vector<std::string>& overrides = {});
  Config(Config&&) noexcept;
  Config& operator=(Config&&) noexcept;
  ~Config();

  ConfigTable root() const;
  // Throws InputError naming the first key (file:line) that no component read.
  void CheckAllKeysUsed() const;
  // Top-level tables that this command does not read (e.g. `vsl evaluate` ignores [train]):
  // CheckAllKeysUsed() skips them instead of calling their keys unknown.
  void IgnoreTables(const std::vector<std::string>& tables) const {
    for (const auto& t : tables) ignored_.insert(t);
  }
  // Whole effective config (file + overrides) as TOML text, for HDF5 attributes and runs.
  std::string ToToml() const;
  // The named top-level tables that exist, in the order given, as TOML text, each without
  // the keys of drop_keys ("buffer.av_law"): `vsl calibrate --twin-out` assembles a config
  // from tables of two others.
  std::string TablesToToml(const std::vector<std::string>& tables,
                           const std::vector<std::string>& drop_keys = {}) const;
  const std::string& source_name() const { return source_; }
  // Keys given via --set, recorded so errors can say so.
  bool IsOverride(const std::string& dotted) const { return overridden_.count(dotted) > 0; }
  // "file:line" of a dotted key ("buffer.decel_mps2", "road.zone[1].end_m"): the line of the
  // key, else of the deepest table on its path that exists; "--set" for an override.
  std::string WhereKey(const std::string& dotted) const;
  // Throws InputError "<where>: key '<dotted>': <message>" (the ConfigTable::Fail format).
  [[noreturn]] void FailKey(const std::string& dotted, const std::string& message) const;

 private:
  friend class ConfigTable;
  Config();
  void MarkUsed(const std::string& dotted) const { used_.insert(dotted); }
  std::string source_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::set<std::string> overridden_;
  mutable std::set<std::string> used_;
  mutable std::set<std::string> ignored_;
};

// The one way a validation error gains its place in the file: runs f() and re-throws a
// vsl::KeyError it throws as InputError "<file>:<line>: key '<key>': <message>"
// (Config::FailKey). Other exceptions pass through unchanged. Parse functions call it
// around the Validate() of the options they built.
template <typename F>
decltype(auto) WithKeyLocations(const Config& config, F&& f);

}  // namespace vsl::io

#include "src/util/input_error.h"

namespace vsl::io {

template <typename F>
decltype(auto) WithKeyLocations(const Config& config, F&& f) {
  try {
    return f();
  } catch (const KeyError& e) {
    config.FailKey(e.key(), e.message());
  }
}

}  // namespace vsl::io

#endif  // VSL_SRC_IO_CONFIG_H_
