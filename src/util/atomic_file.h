// Atomic output files (CONTRIBUTING: "a failure leaves no partial file").
// A writer fills a temporary file in the same directory as the final path, then Commit()
// flushes it to disk and renames it over the final path (rename(2) is atomic within one
// file system). If Commit() is never reached (exception, early return), the destructor
// removes the temporary, so readers see either the old file, the complete new one, or none.
#ifndef VSL_SRC_UTIL_ATOMIC_FILE_H_
#define VSL_SRC_UTIL_ATOMIC_FILE_H_

#include <string>

namespace vsl::util {

class AtomicOutput {
 public:
  // Reserves "<final_path>.tmp.<pid>" as the temporary path. Nothing is created on disk;
  // the caller writes temp_path() with any library (ofstream, HDF5, ...).
  explicit AtomicOutput(std::string final_path);
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  AtomicOutput(AtomicOutput&& other) noexcept;
  AtomicOutput& operator=(AtomicOutput&&) = delete;
  // Removes the temporary unless Commit() succeeded.
  ~AtomicOutput();

  const std::string& final_path() const { return final_path_; }
  const std::string& temp_path() const { return temp_path_; }
  bool committed() const { return committed_; }
  // fsyncs the temporary (which must be closed by its writer), renames it to final_path and
  // fsyncs the directory. Throws std::runtime_error (temp removed) when the temporary is
  // missing or the rename fails.
  void Commit();

 private:
  std::string final_path_;
  std::string temp_path_;
  bool committed_ = false;
};

// Writes bytes to path atomically (temporary + rename). Throws std::runtime_error on failure,
// leaving any previous file at path untouched.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// Throws vsl::InputError naming `what` (e.g. "--out") when the directory that would hold
// path does not exist or is not writable, so a command can reject a bad output path before
// doing any work.
void CheckOutputPathWritable(const std::string& path, const std::string& what);

}  // namespace vsl::util

#endif  // VSL_SRC_UTIL_ATOMIC_FILE_H_
