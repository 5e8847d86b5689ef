// Structural check of a TorchScript archive; see policy_archive.h.
#include "src/planner/policy_archive.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>

#include <zlib.h>

#include <vector>

#include "src/util/input_error.h"

namespace vsl::planner {
namespace {

[[noreturn]] void Corrupt(const std::string& name, const std::string& what) {
  throw InputError(name + ": corrupt policy archive: " + what);
}

uint64_t Le(const unsigned char* p, int bytes) {
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// Argument layout of a pickle opcode (pickletools.opcodes): a fixed byte count, a
// little-endian length of `len_bytes` followed by that many bytes, or newline-terminated
// text lines. kUnknown stops the walk.
struct Arg {
  enum Kind { kNone, kFixed, kCounted, kLines, kUnknown } kind;
  int n;  // kFixed: bytes; kCounted: bytes of the length; kLines: number of lines
};

Arg ArgOf(unsigned char op) {
  switch (op) {
    // No argument.
    case '(': case '.': case '0': case '1': case '2': case 'N': case 'R': case 'a':
    case 'b': case 'd': case 'e': case 'l': case 'o': case 's': case 't': case 'u':
    case '}': case ']': case ')': case 'Q': case 0x85: case 0x86: case 0x87: case 0x88:
    case 0x89: case 0x8f: case 0x90: case 0x91: case 0x92: case 0x93: case 0x94:
    case 0x97: case 0x98:
      return {Arg::kNone, 0};
    case 'K': case 'q': case 'h': case 0x80: case 0x82:  // 1-byte args
      return {Arg::kFixed, 1};
    case 'M': case 0x83:
      return {Arg::kFixed, 2};
    case 'J': case 'r': case 'j': case 0x84:
      return {Arg::kFixed, 4};
    case 'G':
      return {Arg::kFixed, 8};
    case 0x8a: case 'C': case 'U': case 0x8c:  // LONG1, SHORT_BINBYTES/STRING/UNICODE
      return {Arg::kCounted, 1};
    case 0x8b: case 'B': case 'T': case 'X':  // LONG4, BINBYTES, BINSTRING, BINUNICODE
      return {Arg::kCounted, 4};
    case 0x8d: case 0x8e: case 0x96:  // BINUNICODE8, BINBYTES8, BYTEARRAY8
      return {Arg::kCounted, 8};
    case 0x95:  // FRAME: an 8-byte frame length, the frame follows inline
      return {Arg::kFixed, 8};
    case 'c': case 'i':  // GLOBAL, INST: module and name lines
      return {Arg::kLines, 2};
    case 'I': case 'L': case 'F': case 'S': case 'V': case 'P': case 'g': case 'p':
      return {Arg::kLines, 1};
    default:
      return {Arg::kUnknown, 0};
  }
}

}  // namespace

void CheckPickleLengths(const unsigned char* d, std::size_t n, const std::string& name) {
  std::size_t i = 0;
  while (i < n) {
    const unsigned char op = d[i];
    const std::size_t at = i++;
    const Arg a = ArgOf(op);
    if (a.kind == Arg::kUnknown) return;  // not provably bad: let LibTorch decide
    if (op == '.') return;                // STOP
    if (a.kind == Arg::kFixed) {
      if (n - i < static_cast<std::size_t>(a.n))
        Corrupt(name, "pickle opcode at byte " + std::to_string(at) + " is cut short");
      if (op == 0x95 && Le(d + i, 8) > n - i - 8)
        Corrupt(name, "pickle FRAME at byte " + std::to_string(at) + " claims " +
                          std::to_string(Le(d + i, 8)) + " bytes, " +
                          std::to_string(n - i - 8) + " remain");
      i += static_cast<std::size_t>(a.n);
    } else if (a.kind == Arg::kCounted) {
      if (n - i < static_cast<std::size_t>(a.n))
        Corrupt(name, "pickle length at byte " + std::to_string(at) + " is cut short");
      const uint64_t len = Le(d + i, a.n);
      i += static_cast<std::size_t>(a.n);
      if (len > n - i)
        Corrupt(name, "pickle opcode 0x" + [&] {
          char b[3];
          std::snprintf(b, sizeof b, "%02x", op);
          return std::string(b);
        }() + " at byte " + std::to_string(at) + " claims " + std::to_string(len) +
                          " bytes, " + std::to_string(n - i) + " remain");
      i += static_cast<std::size_t>(len);
    } else if (a.kind == Arg::kLines) {
      for (int k = 0; k < a.n; ++k) {
        const void* nl = std::memchr(d + i, '\n', n - i);
        if (nl == nullptr)
          Corrupt(name, "pickle text argument at byte " + std::to_string(at) + " never ends");
        i = static_cast<std::size_t>(static_cast<const unsigned char*>(nl) - d) + 1;
      }
    }
  }
}

void CheckPolicyArchive(const std::string& bytes, const std::string& name,
                        std::uint64_t max_entry_bytes) {
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  // End of central directory (APPNOTE 4.3.16): 22 bytes + comment (<= 65535), at the end.
  if (n < 22) Corrupt(name, "too short for a ZIP archive (" + std::to_string(n) + " bytes)");
  std::size_t eocd = std::string::npos;
  const std::size_t lo = n >= 22 + 65535 ? n - 22 - 65535 : 0;
  for (std::size_t p = n - 22 + 1; p-- > lo;) {
    if (Le(b + p, 4) == 0x06054b50) {
      eocd = p;
      break;
    }
  }
  if (eocd == std::string::npos) Corrupt(name, "no ZIP end-of-central-directory record");
  uint64_t entries = Le(b + eocd + 10, 2);
  uint64_t cd_size = Le(b + eocd + 12, 4);
  uint64_t cd_off = Le(b + eocd + 16, 4);
  if (cd_off == 0xffffffffu || entries == 0xffff) {
    // ZIP64 (APPNOTE 4.3.14/4.3.15): the locator just before the EOCD points at the real
    // record; read the 64-bit entry count, size and offset of the central directory.
    if (eocd < 20 || Le(b + eocd - 20, 4) != 0x07064b50) Corrupt(name, "bad ZIP64 locator");
    const uint64_t rec = Le(b + eocd - 20 + 8, 8);
    if (rec > n - 56 || Le(b + rec, 4) != 0x06064b50) Corrupt(name, "bad ZIP64 record");
    entries = Le(b + rec + 32, 8);
    cd_size = Le(b + rec + 40, 8);
    cd_off = Le(b + rec + 48, 8);
  }
  if (cd_off > n || cd_size > n - cd_off) Corrupt(name, "central directory outside the file");
  std::size_t p = static_cast<std::size_t>(cd_off);
  for (uint64_t k = 0; k < entries; ++k) {
    if (p + 46 > n || Le(b + p, 4) != 0x02014b50)
      Corrupt(name, "central directory entry " + std::to_string(k) + " is malformed");
    const uint64_t method = Le(b + p + 10, 2);
    uint64_t csize = Le(b + p + 20, 4), usize = Le(b + p + 24, 4);
    const uint64_t name_len = Le(b + p + 28, 2), extra_len = Le(b + p + 30, 2),
                   comment_len = Le(b + p + 32, 2);
    uint64_t local = Le(b + p + 42, 4);
    if (p + 46 + name_len + extra_len + comment_len > n)
      Corrupt(name, "central directory entry " + std::to_string(k) + " runs past the file");
    const std::string entry(bytes, p + 46, static_cast<std::size_t>(name_len));
    // ZIP64 extended information (APPNOTE 4.5.3): the 64-bit values replace 0xffffffff.
    for (std::size_t e = p + 46 + name_len; e + 4 <= p + 46 + name_len + extra_len;) {
      const uint64_t id = Le(b + e, 2), sz = Le(b + e + 2, 2);
      std::size_t q = e + 4;
      if (id == 0x0001) {
        if (usize == 0xffffffffu && q + 8 <= e + 4 + sz) usize = Le(b + q, 8), q += 8;
        if (csize == 0xffffffffu && q + 8 <= e + 4 + sz) csize = Le(b + q, 8), q += 8;
        if (local == 0xffffffffu && q + 8 <= e + 4 + sz) local = Le(b + q, 8), q += 8;
      }
      e += 4 + sz;
    }
    if (usize > max_entry_bytes || csize > max_entry_bytes)
      Corrupt(name, entry + " claims " + std::to_string(usize) + " bytes");
    if (local > n || n - local < 30 || Le(b + local, 4) != 0x04034b50)
      Corrupt(name, entry + ": local header outside the file or malformed");
    const uint64_t data = local + 30 + Le(b + local + 26, 2) + Le(b + local + 28, 2);
    if (data > n || csize > n - data) Corrupt(name, entry + ": data runs past the end of the file");
    if (method == 0 && csize != usize)
      Corrupt(name, entry + ": stored entry with sizes " + std::to_string(csize) + " and " +
                        std::to_string(usize));
    // CRC-32 of the contents (APPNOTE 4.4.7): LibTorch's reader does not verify it, so a
    // file damaged anywhere inside an entry would otherwise be parsed as if it were whole.
    const uint64_t crc_want = Le(b + p + 16, 4);
    uLong crc = crc32(0L, Z_NULL, 0);
    if (method == 0) {
      crc = crc32(crc, b + data, static_cast<uInt>(csize));
    } else if (method == 8) {
      std::vector<unsigned char> out(static_cast<std::size_t>(usize) + 1);
      z_stream zs{};
      if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) Corrupt(name, "zlib initialisation failed");
      zs.next_in = const_cast<Bytef*>(b + data);
      zs.avail_in = static_cast<uInt>(csize);
      zs.next_out = out.data();
      zs.avail_out = static_cast<uInt>(out.size());
      const int rc = inflate(&zs, Z_FINISH);
      const uint64_t got = zs.total_out;
      inflateEnd(&zs);
      if (rc != Z_STREAM_END || got != usize)
        Corrupt(name, entry + ": compressed data does not inflate to its " +
                          std::to_string(usize) + " bytes");
      crc = crc32(crc, out.data(), static_cast<uInt>(usize));
    } else {
      Corrupt(name, entry + ": unsupported compression method " + std::to_string(method));
    }
    if (crc != crc_want) Corrupt(name, entry + ": CRC-32 mismatch (the file is damaged)");
    if (method == 0 && entry.size() > 4 && entry.compare(entry.size() - 4, 4, ".pkl") == 0)
      CheckPickleLengths(b + data, static_cast<std::size_t>(csize), name + ":" + entry);
    p += static_cast<std::size_t>(46 + name_len + extra_len + comment_len);
  }
}

void CheckPolicyArchiveFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open TorchScript archive");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CheckPolicyArchive(bytes, path);
}

}  // namespace vsl::planner
