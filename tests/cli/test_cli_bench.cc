// `vdbscan bench`: suites are found, run with their peers, recorded, and failures reported.
// Uses stand-in suites (shell scripts) so that the test checks the command, not the timings.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

void writeScript(const std::string& path, const std::string& body) {
  std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
  fs::permissions(path, fs::perms::owner_all);
}

struct FakeSuites {
  std::string root = tempDir("cli-bench");
  std::string bench = root + "/bench";
  std::string peers = root + "/peers";
  FakeSuites() {
    fs::create_directories(bench);
    fs::create_directories(peers);
    // A suite echoes its arguments, so the test sees the filter being passed on.
    writeScript(bench + "/bench_alpha", "echo \"alpha table $*\"");
    writeScript(bench + "/bench_broken", "echo broken; exit 3");
    std::ofstream(bench + "/bench_not_executable") << "x";
    writeScript(peers + "/alpha_peers.sh", "echo alpha peer row");
  }
  std::string dirs() const {
    return " --bench-dir " + shellQuote(bench) + " --peers-dir " + shellQuote(peers);
  }
};

TEST(CliBench, ListsExecutableSuitesWithTheirPeers) {
  FakeSuites f;
  auto r = runCli("bench --list" + f.dirs());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "alpha  + alpha_peers.sh\nbroken\n");
}

TEST(CliBench, RunsSuiteThenPeersAndKeepsTheOutput) {
  FakeSuites f;
  const std::string out = f.root + "/out";
  auto r = runCli("bench alpha --filter 'BM_x.*'" + f.dirs() + " --out " + shellQuote(out) + " --json " +
                  shellQuote(f.root + "/r.json"));
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string text = readTextFile(out + "/alpha.txt");
  const auto table = text.find("alpha table --benchmark_counters_tabular=true --benchmark_filter=BM_x.*");
  const auto peer = text.find("alpha peer row");
  ASSERT_NE(table, std::string::npos) << text;
  ASSERT_NE(peer, std::string::npos) << text;
  EXPECT_LT(table, peer);
  EXPECT_EQ(r.out, text);
  const auto report = readJson(f.root + "/r.json");
  EXPECT_EQ(report["summary"]["failed"], 0);
  EXPECT_EQ(report["summary"]["suites"][0]["suite"], "alpha");
  EXPECT_EQ(report["summary"]["suites"][0]["peers"].size(), 1u);
}

TEST(CliBench, FailingSuiteExitsWithOneAfterRunningTheOthers) {
  FakeSuites f;
  auto r = runCli("bench broken alpha --no-peers" + f.dirs());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("alpha table"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("alpha peer row"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("suite broken failed (exit status 3)"), std::string::npos) << r.err;
}

TEST(CliBench, UnknownSuiteOrEmptyFolderIsBadInput) {
  FakeSuites f;
  auto r = runCli("bench gamma" + f.dirs());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("gamma: no such benchmark suite (known: alpha, broken)"), std::string::npos) << r.err;
  auto e = runCli("bench --bench-dir " + shellQuote(f.peers));
  EXPECT_EQ(e.status, 2);
  EXPECT_NE(e.err.find(f.peers), std::string::npos) << e.err;
}

}  // namespace
}  // namespace vdbscan::test
