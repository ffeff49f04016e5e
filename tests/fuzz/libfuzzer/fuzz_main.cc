// libFuzzer driver of the reader targets (tests/fuzz/fuzz_targets.h). One binary for all:
// VDBSCAN_FUZZ_TARGET names the target; when the corpus folder given as
// VDBSCAN_FUZZ_SEED_DIR is empty, the target's seeds are written into it first.
// tools/scripts/fuzz.sh runs each target for a time budget.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz/fuzz_targets.h"

namespace {
const vdbscan::fuzz::Target* g_target = nullptr;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* name = std::getenv("VDBSCAN_FUZZ_TARGET");
  g_target = name ? vdbscan::fuzz::findTarget(name) : nullptr;
  if (!g_target) {
    std::fprintf(stderr, "set VDBSCAN_FUZZ_TARGET to one of:");
    for (const auto& t : vdbscan::fuzz::targets()) std::fprintf(stderr, " %s", t.name);
    std::fprintf(stderr, "\n");
    std::exit(2);
  }
  if (const char* seed_dir = std::getenv("VDBSCAN_FUZZ_SEED_DIR")) {
    namespace fs = std::filesystem;
    fs::create_directories(seed_dir);
    if (fs::is_empty(seed_dir)) {
      int n = 0;
      for (const std::string& seed : g_target->seeds()) {
        std::ofstream(std::string(seed_dir) + "/seed" + std::to_string(n++), std::ios::binary) << seed;
      }
    }
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  vdbscan::fuzz::runTarget(*g_target, data, size);
  return 0;
}
