// The run directory of both trainers (`vsl train`, agents/trainer.h; `vsl tse train`,
// agents/tse/trainer.h): config.toml, metrics.csv, eval.csv, ckpt_<n>.pt (the newest
// `keep` kept) and best.pt. Every file is written atomically (src/util/atomic_file.h), CSV rows
// are appended and flushed one by one, and a row cut short by a crash is dropped on resume.
//
// Distributed runs: only the writer (rank 0) touches the directory. A RunDirectory built
// with writer = false does nothing in any write method, so the rank-0-writes rule lives
// here and nowhere else. No LibTorch in this header.
#ifndef VSL_AGENTS_RUN_DIR_H_
#define VSL_AGENTS_RUN_DIR_H_

#include <cstdint>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace vsl::agents {

// A number in a CSV cell: %.9g, "nan" for NaN.
std::string CsvNumber(double v);

// ckpt_<n>.pt files of a directory, sorted by n (absent directory: none).
std::vector<std::pair<int64_t, std::string>> ListCheckpoints(const std::string& dir);
// Newest ckpt_<n>.pt of dir, "" if none.
std::string LatestCheckpoint(const std::string& dir);
// A checkpoint file as given, or a run directory's best.pt, else its newest ckpt_<n>.pt.
// vsl::InputError naming `what` (e.g. "--checkpoint") when the directory holds neither.
std::string ResolveCheckpoint(const std::string& file_or_run_dir, const std::string& what);

class RunDirectory {
 public:
  // key: the config key of the directory in messages ("output.run_dir").
  RunDirectory(std::string dir, std::string key, bool writer);

  const std::string& dir() const { return dir_; }
  bool writer() const { return writer_; }
  std::string Path(const std::string& name) const;

  // A new run: InputError when dir already holds a run (a checkpoint or metrics.csv) or
  // cannot be created; then writes config.toml and the CSV headers. Non-writers do nothing
  // (rank 0 checks for every rank, agents/trainer.cc).
  void CreateNew(const std::string& config_text, const std::string& metrics_header,
                 const std::string& eval_header) const;
  // A run to continue: its newest checkpoint (InputError when none), readable by any rank.
  std::string LatestForResume() const;
  // On resume: drops the CSV rows after `last` (first field) and any row cut short, and
  // removes temporaries of writes that a killed process left behind.
  void PrepareResume(const std::string& metrics_header, const std::string& eval_header,
                     int64_t last) const;

  // ckpt_<n>.pt, then prunes to the newest `keep`; returns the path (also on non-writers).
  std::string WriteCheckpoint(int64_t n, const std::string& bytes, int keep) const;
  void WriteBest(const std::string& bytes) const;

  // metrics.csv / eval.csv opened for appending (writers only).
  void OpenCsv();
  void AppendMetrics(const std::string& row) { Append(metrics_, "metrics.csv", row); }
  void AppendEval(const std::string& row) { Append(eval_, "eval.csv", row); }
  void CloseCsv();

 private:
  void Append(std::ofstream& f, const char* name, const std::string& row);

  std::string dir_, key_;
  bool writer_;
  std::ofstream metrics_, eval_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_RUN_DIR_H_
