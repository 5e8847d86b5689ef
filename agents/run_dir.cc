#include "agents/run_dir.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "src/util/atomic_file.h"
#include "src/util/input_error.h"

namespace vsl::agents {
namespace fs = std::filesystem;
namespace {

bool AllDigits(const std::string& s) {
  return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
}

// Keeps the header and the complete rows whose first field <= last.
void TruncateCsv(const std::string& path, const std::string& header, int64_t last) {
  std::ifstream in(path, std::ios::binary);
  std::string out = header;
  if (in) {
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    size_t pos = text.find('\n');
    if (pos != std::string::npos) {
      ++pos;
      while (pos < text.size()) {
        const size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) break;  // a row cut short by a crash is dropped
        const std::string line = text.substr(pos, nl - pos);
        char* end = nullptr;
        const long long n = std::strtoll(line.c_str(), &end, 10);
        if (end != line.c_str() && n <= last) out += line + "\n";
        pos = nl + 1;
      }
    }
  }
  util::WriteFileAtomic(path, out);
}

// "<name>.tmp.<pid>" of util::AtomicOutput, left by a process killed mid-write.
bool IsStaleTemporary(const std::string& name) {
  const size_t k = name.rfind(".tmp.");
  return k != std::string::npos && k > 0 && AllDigits(name.substr(k + 5));
}

}  // namespace

std::string CsvNumber(double v) {
  if (std::isnan(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::vector<std::pair<int64_t, std::string>> ListCheckpoints(const std::string& dir) {
  std::vector<std::pair<int64_t, std::string>> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("ckpt_", 0) != 0 || name.size() < 9 ||
        name.compare(name.size() - 3, 3, ".pt") != 0)
      continue;
    const std::string num = name.substr(5, name.size() - 8);
    if (!AllDigits(num)) continue;
    out.emplace_back(std::stoll(num), entry.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string LatestCheckpoint(const std::string& dir) {
  const auto c = ListCheckpoints(dir);
  return c.empty() ? std::string() : c.back().second;
}

std::string ResolveCheckpoint(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return path;
  const fs::path best = fs::path(path) / "best.pt";
  if (fs::exists(best, ec)) return best.string();
  const std::string latest = LatestCheckpoint(path);
  if (latest.empty())
    throw InputError(what + " '" + path + "': run directory holds no best.pt or ckpt_*.pt");
  return latest;
}

// ---------------------------------------------------------------------------------------
RunDirectory::RunDirectory(std::string dir, std::string key, bool writer)
    : dir_(std::move(dir)), key_(std::move(key)), writer_(writer) {}

std::string RunDirectory::Path(const std::string& name) const {
  return (fs::path(dir_) / name).string();
}

void RunDirectory::CreateNew(const std::string& config_text, const std::string& metrics_header,
                             const std::string& eval_header) const {
  if (!writer_) return;
  std::error_code ec;
  if (fs::exists(dir_, ec) &&
      (!ListCheckpoints(dir_).empty() || fs::exists(Path("metrics.csv"), ec)))
    throw InputError("key '" + key_ + "': '" + dir_ +
                     "' already holds a training run; continue it with --resume " + dir_ +
                     " or choose another " + key_);
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_))
    throw InputError("key '" + key_ + "': cannot create '" + dir_ + "': " + ec.message());
  util::WriteFileAtomic(Path("config.toml"), config_text);
  util::WriteFileAtomic(Path("metrics.csv"), metrics_header);
  util::WriteFileAtomic(Path("eval.csv"), eval_header);
}

std::string RunDirectory::LatestForResume() const {
  const std::string latest = LatestCheckpoint(dir_);
  if (latest.empty()) throw InputError("--resume '" + dir_ + "': no ckpt_<n>.pt to resume");
  return latest;
}

void RunDirectory::PrepareResume(const std::string& metrics_header, const std::string& eval_header,
                                 int64_t last) const {
  if (!writer_) return;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir_, ec))
    if (IsStaleTemporary(entry.path().filename().string())) fs::remove(entry.path(), ec);
  TruncateCsv(Path("metrics.csv"), metrics_header, last);
  TruncateCsv(Path("eval.csv"), eval_header, last);
}

std::string RunDirectory::WriteCheckpoint(int64_t n, const std::string& bytes, int keep) const {
  const std::string path = Path("ckpt_" + std::to_string(n) + ".pt");
  if (!writer_) return path;
  util::WriteFileAtomic(path, bytes);
  const auto ckpts = ListCheckpoints(dir_);
  std::error_code ec;
  for (size_t k = 0; k + static_cast<size_t>(keep) < ckpts.size(); ++k)
    fs::remove(ckpts[k].second, ec);
  return path;
}

void RunDirectory::WriteBest(const std::string& bytes) const {
  if (writer_) util::WriteFileAtomic(Path("best.pt"), bytes);
}

void RunDirectory::OpenCsv() {
  if (!writer_) return;
  metrics_.open(Path("metrics.csv"), std::ios::app | std::ios::binary);
  eval_.open(Path("eval.csv"), std::ios::app | std::ios::binary);
  if (!metrics_ || !eval_)
    throw std::runtime_error(dir_ + ": cannot append to the run's CSV files");
}

void RunDirectory::Append(std::ofstream& f, const char* name, const std::string& row) {
  if (!writer_) return;
  f << row << '\n';
  f.flush();
  // Appends are crash-safe: a row cut short by a crash is dropped on resume, and a failed
  // write (disk full) stops the run instead of losing rows silently.
  if (!f) throw std::runtime_error(Path(name) + ": write failed (disk full?)");
}

void RunDirectory::CloseCsv() {
  metrics_.close();
  eval_.close();
}

}  // namespace vsl::agents
