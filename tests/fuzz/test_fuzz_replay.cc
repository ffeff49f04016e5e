// The fuzz targets under ctest: every target reads its valid seeds without error (so the
// harness really reaches the reader), and every saved crasher of tests/fuzz/regressions/
// <target>/ is refused or read without escaping (under VDBSCAN_SANITIZE: without an invalid
// access either). A regression of a fixed crash fails here.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include "fuzz/fuzz_targets.h"
#include "vdbscan/core/error.h"

namespace fs = std::filesystem;

namespace vdbscan::fuzz {
namespace {

TEST(FuzzTargets, EveryTargetReadsItsSeeds) {
  ASSERT_GE(targets().size(), 18u);
  for (const Target& t : targets()) {
    std::vector<std::string> seeds;
    ASSERT_NO_THROW(seeds = t.seeds()) << t.name;
    ASSERT_FALSE(seeds.empty()) << t.name;
    for (std::size_t i = 0; i < seeds.size(); ++i) {
      const auto* data = reinterpret_cast<const std::uint8_t*>(seeds[i].data());
      try {
        t.run(data, seeds[i].size());
      } catch (const std::exception& e) {
        ADD_FAILURE() << t.name << " seed " << i << ": " << e.what();
      }
    }
  }
}

TEST(FuzzTargets, EmptyAndTruncatedSeedsAreRefusedCleanly) {
  // Cheap deterministic mutations: every prefix length of every seed in 16 steps.
  for (const Target& t : targets()) {
    for (const std::string& seed : t.seeds()) {
      for (std::size_t k = 0; k < 16; ++k) {
        const std::size_t n = seed.size() * k / 16;
        EXPECT_NO_THROW(runTarget(t, reinterpret_cast<const std::uint8_t*>(seed.data()), n))
            << t.name << " prefix " << n;
      }
    }
  }
}

/// Mutations per target in MutatedSeedsAreHandled: 100 by default (about 20 s in all);
/// VDBSCAN_FUZZ_MUTATIONS=N for a longer run (docs/reliability.md).
std::size_t mutationCount() {
  const char* env = std::getenv("VDBSCAN_FUZZ_MUTATIONS");
  return env ? std::size_t(std::strtoull(env, nullptr, 10)) : 100;
}

/// One random edit of `s`: flip bits, overwrite with an interesting byte or number, insert,
/// delete, duplicate a span, or cut.
void mutate(std::string& s, std::mt19937_64& rng) {
  auto pick = [&](std::size_t n) { return n ? std::size_t(rng() % n) : 0; };
  static const char* const tokens[] = {
      "0",  "-1", "4294967296", "2147483647", "1e308", "nan", "inf", "\xff\xff\xff\xff",
      "\n", " ",  "[",          "]",          "{",     "}",   "("};
  switch (rng() % 7) {
    case 0:
      if (!s.empty()) s[pick(s.size())] ^= char(1u << (rng() % 8));
      break;
    case 1:
      if (!s.empty()) s[pick(s.size())] = char(rng() % 2 ? 0xff : 0);
      break;
    case 2:
      s.insert(pick(s.size() + 1), tokens[pick(sizeof tokens / sizeof *tokens)]);
      break;
    case 3:
      if (!s.empty()) s.erase(pick(s.size()), 1 + pick(16));
      break;
    case 4:
      if (!s.empty()) {
        const std::size_t a = pick(s.size()), n = std::min<std::size_t>(1 + pick(64), s.size() - a);
        s.insert(pick(s.size() + 1), s.substr(a, n));
      }
      break;
    case 5:
      s.resize(pick(s.size() + 1));
      break;
    default: {
      // Overwrite 4 bytes with a little-endian extreme (sizes in binary headers).
      if (s.size() >= 4) {
        const std::uint32_t v = rng() % 2 ? 0xffffffffu : 0x7fffffffu;
        std::memcpy(&s[pick(s.size() - 3)], &v, 4);
      }
      break;
    }
  }
}

TEST(FuzzTargets, MutatedSeedsAreHandled) {
  // A deterministic mutation fuzzer over the seeds (1 to 4 edits each), in the normal build:
  // no input may escape with anything but InputError / IoError, or crash the test.
  const std::size_t count = mutationCount();
  std::mt19937_64 rng(19);
  for (const Target& t : targets()) {
    const auto seeds = t.seeds();
    for (std::size_t i = 0; i < count; ++i) {
      std::string input = seeds[i % seeds.size()];
      const int edits = 1 + int(rng() % 4);
      for (int e = 0; e < edits; ++e) mutate(input, rng);
      // A crash kills the test: VDBSCAN_FUZZ_LAST=FILE keeps the input that did it, to be
      // saved under tests/fuzz/regressions/<target>/.
      if (const char* last = std::getenv("VDBSCAN_FUZZ_LAST"))
        std::ofstream(last, std::ios::binary | std::ios::trunc) << input;
      EXPECT_NO_THROW(runTarget(t, reinterpret_cast<const std::uint8_t*>(input.data()), input.size()))
          << t.name << " mutation " << i;
    }
  }
  RecordProperty("executions_per_target", int(count));
}

TEST(FuzzTargets, SavedCrashersAreHandled) {
  const fs::path root = fs::path(VDBSCAN_FUZZ_REGRESSIONS);
  ASSERT_TRUE(fs::is_directory(root)) << root;
  std::size_t replayed = 0;
  for (const auto& dir : fs::directory_iterator(root)) {
    if (!dir.is_directory()) continue;
    const Target* t = findTarget(dir.path().filename().string());
    ASSERT_NE(t, nullptr) << "no fuzz target named " << dir.path().filename();
    for (const auto& f : fs::directory_iterator(dir.path())) {
      std::ifstream in(f.path(), std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      EXPECT_NO_THROW(runTarget(*t, reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()))
          << f.path();
      ++replayed;
    }
  }
  RecordProperty("replayed", int(replayed));
}

}  // namespace
}  // namespace vdbscan::fuzz
