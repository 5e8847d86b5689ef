// libFuzzer targets, one per parser that takes outside data (issue 12). Each target is a
// plain function here so that the normal suite replays the seed corpora and every
// regression input through it (fuzz_replay_test.cc); scripts/fuzz.sh builds each one with
// clang's -fsanitize=fuzzer,address,undefined into its own binary (VSL_LIBFUZZER_TARGET
// selects the target that gets the LLVMFuzzerTestOneInput entry point).
//
// Contract checked by every target: bad input may only raise vsl::InputError (the exit-2
// path of the CLI); any other exception, a crash or a sanitizer report is a bug.
#ifndef VSL_TESTS_FUZZ_FUZZ_TARGETS_H_
#define VSL_TESTS_FUZZ_FUZZ_TARGETS_H_

#include <cstddef>
#include <cstdint>

namespace vsl::fuzz {

// TOML text, then optionally a line "---" followed by one --set override per line; parsed
// as an environment config ([road] ... [av]) and as a planner config.
int FuzzConfig(const uint8_t* data, size_t size);
// A TSE CSV (time_s,position_m,speed_mps); a parsed file is also planned on.
int FuzzTseCsv(const uint8_t* data, size_t size);
// A pings CSV (vehicle_id,time_s,position_m,lane,speed_mps).
int FuzzPingsCsv(const uint8_t* data, size_t size);
// A TorchScript policy archive: TorchPolicy::Load and its contract checks.
int FuzzPolicy(const uint8_t* data, size_t size);

}  // namespace vsl::fuzz

#endif  // VSL_TESTS_FUZZ_FUZZ_TARGETS_H_
