// A cheap structural check of a TorchScript archive before LibTorch parses it (issue 12,
// found by scripts/fuzz.sh): LibTorch 1.13's unpickler trusts the length fields of the
// pickle opcodes, so a policy file with one corrupted length makes torch::jit::load
// reserve gigabytes (3.4 GB, 20 s, for a 28 KB file) before it fails. The planner runs
// unattended next to a fleet; a bad file must be refused at once.
//
// Checked, for the archive's ZIP structure (PKWARE APPNOTE 6.3, sections 4.3.7, 4.3.12,
// 4.3.16): the end-of-central-directory record is found and consistent; every entry's
// local header, name and data lie inside the file; stored entries (method 0) have equal
// compressed and uncompressed sizes; no entry claims more than max_entry_bytes.
// For every stored *.pkl entry (the pickles TorchScript reads: data.pkl, constants.pkl):
// a walk over the pickle opcodes (Python's pickletools opcode table, protocols 0-5) checks
// that no length-prefixed argument (BINUNICODE, BINBYTES, BINSTRING, LONG1/4, FRAME, the
// 8-byte forms, ...) reaches past the end of the stream. The walk stops, accepting, at
// the first opcode it does not know: it only ever rejects what is provably truncated, so
// a valid archive is never refused.
#ifndef VSL_SRC_PLANNER_POLICY_ARCHIVE_H_
#define VSL_SRC_PLANNER_POLICY_ARCHIVE_H_

#include <cstddef>
#include <cstdint>
#include <string>

namespace vsl::planner {

// Throws vsl::InputError "<name>: corrupt policy archive: <what>" on the first violation.
void CheckPolicyArchive(const std::string& bytes, const std::string& name,
                        std::uint64_t max_entry_bytes = 256ull << 20);

// Reads the file at path and checks it as above; vsl::InputError names the file when it
// cannot be read. Used by every TorchScript loader (policy, TSE predictor).
void CheckPolicyArchiveFile(const std::string& path);

// The pickle walk alone (exposed for tests): throws vsl::InputError naming the opcode
// offset when a length field reaches past the end of data[0..n).
void CheckPickleLengths(const unsigned char* data, std::size_t n, const std::string& name);

}  // namespace vsl::planner

#endif  // VSL_SRC_PLANNER_POLICY_ARCHIVE_H_
