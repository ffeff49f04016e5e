// The memory budget on the command line (--max-memory, core/memory.h): a volume whose slice
// buffers fit is read and meshed; the same volume under a smaller budget is refused with exit
// 2 before allocating, and the message gives the size it would need.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "cli/cli_runner.h"
#include "support/test_support.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

/// A 40 x 40 x 40 uint8 NRRD holding a 20-voxel cube of 200 in air of 0.
std::string writeCube(const std::string& dir) {
  const std::string path = dir + "/cube.nrrd";
  std::ofstream f(path, std::ios::binary);
  f << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 40 40 40\nencoding: raw\n\n";
  for (int k = 0; k < 40; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) {
        const bool in = i >= 10 && i < 30 && j >= 10 && j < 30 && k >= 10 && k < 30;
        f.put(char(in ? 200 : 0));
      }
  return path;
}

TEST(CliMemory, MaxMemoryReadsWhatFitsAndRefusesWhatDoesNot) {
  const std::string dir = tempDir("cli_memory");
  const std::string cube = writeCube(dir);
  // One slice: 1600 samples x (1 byte stored + 4 as float) = 8000 bytes.
  auto ok = runCli("ct " + shellQuote(cube) + " --threshold 100 --background -1 --max-memory 64M --out " +
                   shellQuote(dir + "/ok.ply") + " --json " + shellQuote(dir + "/ok.json"));
  ASSERT_EQ(ok.status, 0) << ok.err;
  EXPECT_TRUE(fs::exists(dir + "/ok.ply"));
  const auto r = readJson(dir + "/ok.json");
  // The cube is 20^3 = 8000 voxels; the iso-100 surface between 0 and 200 encloses it with its
  // 12 edges cut by the mesher (7942 measured): within 1.5 %.
  EXPECT_NEAR(double(r["summary"]["mesh"]["enclosed_volume"]), 8000.0, 0.015 * 8000.0);

  auto refused = runCli("ct " + shellQuote(cube) + " --threshold 100 --background -1 --max-memory 4k --out " +
                        shellQuote(dir + "/no.ply"));
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("cube.nrrd: one slice of 1600 samples would need 7.8 KB, more than the memory "
                             "budget of 4.0 KB (--max-memory)"),
            std::string::npos)
      << refused.err;
  EXPECT_FALSE(fs::exists(dir + "/no.ply"));

  auto bad = runCli("ct " + shellQuote(cube) + " --max-memory lots --out " + shellQuote(dir + "/b.ply"));
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("--max-memory: memory size 'lots'"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace vdbscan::test
