// The fuzz targets of the readers (docs/reliability.md): one per file format, each taking the
// bytes of a file (or of a small set of files, split at a marker), writing them to a scratch
// folder and calling the reader. A target returns normally when the reader accepts the input
// or refuses it with InputError / IoError (the documented refusals); anything else escapes:
// another exception type, and under ASan/UBSan any invalid access, is a finding.
//
// Two drivers use them: tests/fuzz/libfuzzer/fuzz_main.cc (libFuzzer, VDBSCAN_FUZZ builds,
// run by tools/scripts/fuzz.sh) and tests/fuzz/test_fuzz_replay.cc (ctest: every target on
// its valid seeds and on the saved crashers of tests/fuzz/regressions/<target>/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vdbscan::fuzz {

struct Target {
  const char* name;
  /// Reads `data` as this format; see the file comment for what may escape.
  void (*run)(const std::uint8_t* data, std::size_t size);
  /// Small valid inputs, made with the library's writers (the fuzzer's starting corpus). Each
  /// is read without error.
  std::vector<std::string> (*seeds)();
};

/// Every target, by name.
const std::vector<Target>& targets();
/// The target named `name`, or nullptr.
const Target* findTarget(const std::string& name);

/// Marker between the files of a multi-file input (detached NRRD header | data; DICOM slices).
constexpr const char* kFileSplit = "\n--vdbscan-next-file--\n";

/// The memory budget the targets run under (256 MiB): readers must refuse larger requests
/// before allocating, which keeps every run inside libFuzzer's RSS limit.
constexpr std::uint64_t kFuzzMemoryBudget = std::uint64_t(256) << 20;

/// Calls target.run with the budget set and the expected refusals caught; returns whether
/// the input was accepted.
bool runTarget(const Target& target, const std::uint8_t* data, std::size_t size);

}  // namespace vdbscan::fuzz
