#include "src/util/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <utility>

#include "src/util/input_error.h"

namespace vsl::util {
namespace {

std::string DirectoryOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Best effort: a failed fsync of the file is an error (data may be lost), a file system
// that cannot fsync a directory is not.
void FsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) {
    if (directory) return;
    throw std::runtime_error(path + ": cannot open for fsync: " + std::strerror(errno));
  }
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0 && !directory && err != EINVAL && err != EROFS)
    throw std::runtime_error(path + ": fsync failed: " + std::strerror(err));
}

}  // namespace

AtomicOutput::AtomicOutput(std::string final_path) : final_path_(std::move(final_path)) {
  if (final_path_.empty()) throw InputError("output path is empty");
  temp_path_ = final_path_ + ".tmp." + std::to_string(::getpid());
}

AtomicOutput::AtomicOutput(AtomicOutput&& other) noexcept
    : final_path_(std::move(other.final_path_)),
      temp_path_(std::move(other.temp_path_)),
      committed_(other.committed_) {
  other.committed_ = true;  // the moved-from object must not remove our temporary
}

AtomicOutput::~AtomicOutput() {
  if (!committed_ && !temp_path_.empty()) std::remove(temp_path_.c_str());
}

void AtomicOutput::Commit() {
  if (committed_) throw std::runtime_error(final_path_ + ": output already committed");
  struct stat st;
  if (::stat(temp_path_.c_str(), &st) != 0)
    throw std::runtime_error(final_path_ + ": temporary " + temp_path_ + " was not written");
  FsyncPath(temp_path_, false);
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    const int err = errno;
    std::remove(temp_path_.c_str());
    committed_ = true;
    throw std::runtime_error(final_path_ +
                             ": cannot rename temporary into place: " + std::strerror(err));
  }
  committed_ = true;
  FsyncPath(DirectoryOf(final_path_), true);
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  AtomicOutput out(path);
  {
    std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error(path + ": cannot create " + out.temp_path());
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.close();
    if (!f) throw std::runtime_error(path + ": write failed");
  }
  out.Commit();
}

void CheckOutputPathWritable(const std::string& path, const std::string& what) {
  if (path.empty()) throw InputError(what + ": output path is empty");
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw InputError(what + " '" + path + "': is a directory");
  const std::string dir = DirectoryOf(path);
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw InputError(what + " '" + path + "': directory '" + dir + "' does not exist");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(what + " '" + path + "': directory '" + dir + "' is not writable");
}

}  // namespace vsl::util
