// The one entry list of a checkpoint (agents/archive.h): every field kind written by
// ArchiveOut comes back through ArchiveIn, optional entries keep their defaults when absent,
// the same state serialises to the same bytes, and a missing required entry is an InputError
// naming the file and the key.
#include "agents/archive.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

struct State {
  int small = 0;
  int64_t big = 0;
  bool flag = false;
  double x = 0.0;
  std::string text, bytes;
  std::vector<double> xs;
  std::vector<float> fs;
  std::vector<int> is;
  int64_t optional_count = 5;
  torch::Tensor t;
};

template <class Io, class S>
void Entries(Io& io, S& s) {
  io.Int("small", s.small);
  io.Int("big", s.big);
  io.Flag("flag", s.flag);
  io.Double("x", s.x);
  io.String("text", s.text);
  io.Bytes("bytes", s.bytes);
  io.Doubles("xs", s.xs);
  io.Floats("fs", s.fs);
  io.Ints("ints", s.is);
  io.OptionalInt("optional_count", s.optional_count);
  io.OptionalTensor("t", s.t);
}

TEST(Archive, EntryListRoundTrip) {
  State s;
  s.small = -3;
  s.big = int64_t{1} << 40;
  s.flag = true;
  s.x = 0.1;
  s.text = "[train]\n";
  s.bytes = std::string("\0\1\xff", 3);
  s.xs = {1.5, -2.0};
  s.fs = {0.25f};
  s.is = {16, 32};
  s.optional_count = 9;
  s.t = torch::arange(3);
  torch::nn::Linear m(2, 1);
  const std::string bytes = SerializeTrainerState("test_format", 2, *m, nullptr,
                                                  [&](ArchiveOut& out) { Entries(out, s); });
  ArchiveReader r = ArchiveReader::FromBytes(bytes, "mem.pt", "test file", "test_format", 2);
  State b;
  ArchiveIn in(r);
  Entries(in, b);
  EXPECT_EQ(b.small, -3);
  EXPECT_EQ(b.big, s.big);
  EXPECT_TRUE(b.flag);
  EXPECT_EQ(b.x, 0.1);
  EXPECT_EQ(b.text, s.text);
  EXPECT_EQ(b.bytes, s.bytes);
  EXPECT_EQ(b.xs, s.xs);
  EXPECT_EQ(b.fs, s.fs);
  EXPECT_EQ(b.is, s.is);
  EXPECT_EQ(b.optional_count, 9);
  EXPECT_TRUE(torch::equal(b.t, s.t));
  torch::nn::Linear m2(2, 1);
  r.LoadModule("model", *m2);
  EXPECT_TRUE(torch::equal(m->weight, m2->weight));
  // The same state serialises to the same bytes.
  EXPECT_EQ(SerializeTrainerState("test_format", 2, *m, nullptr,
                                  [&](ArchiveOut& out) { Entries(out, s); }),
            bytes);
}

TEST(Archive, OptionalEntriesKeepTheirDefaults) {
  ArchiveWriter w("test_format", 1);
  w.Int("small", 1);
  ArchiveReader r =
      ArchiveReader::FromBytes(w.Serialize(), "old.pt", "test file", "test_format", 1);
  ArchiveIn in(r);
  State s;
  in.OptionalInt("optional_count", s.optional_count);
  in.OptionalTensor("t", s.t);
  in.Int("small", s.small);
  EXPECT_EQ(s.optional_count, 5);
  EXPECT_FALSE(s.t.defined());
  EXPECT_EQ(s.small, 1);
}

// A missing required entry (torch throws ObjectAttributeError, not c10::Error) is the
// documented InputError naming the file, the kind and the key, for values and tensors.
TEST(Archive, MissingRequiredEntriesAreNamed) {
  ArchiveWriter w("test_format", 1);
  w.Int("small", 1);
  ArchiveReader r =
      ArchiveReader::FromBytes(w.Serialize(), "old.pt", "test file", "test_format", 1);
  for (const char* key : {"big", "xs"}) {
    try {
      if (std::string(key) == "big")
        r.Int(key);
      else
        r.Doubles(key);
      ADD_FAILURE() << key << ": no error";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()),
                std::string("old.pt: test file entry '") + key + "' is missing or malformed");
    }
  }
}

}  // namespace
}  // namespace vsl::agents
