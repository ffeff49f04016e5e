// Atomic writes, output transactions, stale temporaries, output-path checks and the write
// abort a signal triggers (core/atomic_file.h).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

namespace vdbscan {
namespace {

namespace fs = std::filesystem;

std::string slurp(const std::string& p) { return readTextFile(p); }

int temporaries(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) ++n;
  return n;
}

TEST(AtomicFile, TransactionCommitsEveryOutputTogether) {
  const std::string dir = test::tempDir("atomic");
  writeTextAtomically(dir + "/a.txt", "old a");
  writeTextAtomically(dir + "/stale.txt", "stale");
  beginOutputTransaction();
  writeTextAtomically(dir + "/a.txt", "new a");
  writeTextAtomically(dir + "/sub/b.txt", "new b");
  removeAtCommit(dir + "/stale.txt");
  removeAtCommit(dir + "/a.txt");  // written by this run: kept
  // Nothing is visible before the commit.
  EXPECT_EQ(slurp(dir + "/a.txt"), "old a");
  EXPECT_FALSE(fs::exists(dir + "/sub/b.txt"));
  EXPECT_TRUE(fs::exists(dir + "/stale.txt"));
  const auto written = commitOutputs();
  EXPECT_EQ(written.size(), 2u);
  EXPECT_EQ(slurp(dir + "/a.txt"), "new a");
  EXPECT_EQ(slurp(dir + "/sub/b.txt"), "new b");
  EXPECT_FALSE(fs::exists(dir + "/stale.txt"));
  EXPECT_EQ(temporaries(dir), 0);
  EXPECT_FALSE(outputTransactionOpen());
}

TEST(AtomicFile, AbandonedTransactionLeavesEverythingAsItWas) {
  const std::string dir = test::tempDir("atomic");
  writeTextAtomically(dir + "/a.txt", "old a");
  beginOutputTransaction();
  writeTextAtomically(dir + "/a.txt", "new a");
  writeTextAtomically(dir + "/new/deeper/c.txt", "c");
  removeAtCommit(dir + "/a.txt");
  EXPECT_GT(temporaries(dir), 0);
  abandonOutputs();
  EXPECT_EQ(slurp(dir + "/a.txt"), "old a");
  EXPECT_EQ(temporaries(dir), 0);
  EXPECT_FALSE(fs::exists(dir + "/new")) << "folders the run created and left empty are removed";
}

TEST(AtomicFile, CommitRefusesATargetThatBecameAFolder) {
  const std::string dir = test::tempDir("atomic");
  beginOutputTransaction();
  writeTextAtomically(dir + "/a.txt", "a");
  writeTextAtomically(dir + "/b.txt", "b");
  fs::create_directories(dir + "/b.txt");
  const std::string why = test::inputErrorOf([&] { commitOutputs(); });
  EXPECT_NE(why.find("b.txt"), std::string::npos) << why;
  EXPECT_FALSE(fs::exists(dir + "/a.txt")) << "nothing is renamed when one target cannot be";
  EXPECT_FALSE(outputTransactionOpen());
  EXPECT_EQ(temporaries(dir), 0);
}

TEST(AtomicFile, StaleTemporariesOfDeadProcessesAreRemoved) {
  const std::string dir = test::tempDir("atomic");
  const pid_t child = fork();
  if (child == 0) _exit(0);
  ASSERT_GT(child, 0);
  waitpid(child, nullptr, 0);  // its pid now names no process
  const std::string dead = dir + "/.t.ply.tmp" + std::to_string(child) + "_0";
  const std::string mine = dir + "/.t.ply.tmp" + std::to_string(getpid()) + "_99";
  const std::string other = dir + "/.u.ply.tmp" + std::to_string(child) + "_0";
  for (const auto& p : {dead, mine, other}) std::ofstream(p) << "partial";
  fs::create_directories(dir + "/.t.ply.tmp" + std::to_string(child) + "_1/inner");
  writeTextAtomically(dir + "/t.ply", "complete");
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_FALSE(fs::exists(dir + "/.t.ply.tmp" + std::to_string(child) + "_1"));
  EXPECT_TRUE(fs::exists(mine)) << "a live process's temporary stays";
  EXPECT_TRUE(fs::exists(other)) << "another target's temporary stays";
  EXPECT_EQ(slurp(dir + "/t.ply"), "complete");
}

TEST(AtomicFile, OutputPathsAreCheckedBeforeTheWork) {
  const std::string dir = test::tempDir("atomic");
  fs::create_directories(dir + "/folder");
  std::ofstream(dir + "/file") << "x";
  EXPECT_NE(test::inputErrorOf([&] { checkOutputPath(dir + "/folder", "--out"); }).find("--out"),
            std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { checkOutputPath(dir + "/file/x.ply"); }).find("is a file"),
            std::string::npos);
  EXPECT_NO_THROW(checkOutputPath(dir + "/new/deeper/x.ply"));
  EXPECT_NO_THROW(checkOutputPath(dir + "/file"));
  EXPECT_NE(test::inputErrorOf([&] { checkOutputFolder(dir + "/file"); }).find("not a folder"),
            std::string::npos);
  EXPECT_NO_THROW(checkOutputFolder(dir + "/folder"));
  EXPECT_NO_THROW(checkOutputFolder(dir + "/new/out"));
  const std::string fifo = dir + "/fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(test::inputErrorOf([&] { readTextFile(fifo); }).find("FIFO"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { checkOutputPath(fifo); }).find("FIFO"), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { writeTextAtomically(dir + "/folder", "x"); }).find("folder"),
            std::string::npos);
}

TEST(AtomicFile, AWriteFailureIsAWriteError) {
  const std::string dir = test::tempDir("atomic");
  EXPECT_THROW(writeFileAtomically(dir + "/a.bin", [](const std::string&) { throw IoError("disk full"); }),
               WriteError);
  EXPECT_EQ(temporaries(dir), 0);
}

// abortWrites() cannot be undone, so it runs in a child process.
TEST(AtomicFile, AbortedWritesLeaveTheTargetAndNoTemporary) {
  const std::string dir = test::tempDir("atomic");
  writeTextAtomically(dir + "/a.txt", "old");
  const pid_t child = fork();
  if (child == 0) {
    int code = 0;
    try {
      writeFileAtomically(dir + "/a.txt", [&](const std::string& tmp) {
        std::ofstream(tmp) << "new, half";
        abortWrites();  // as the signal handler does, in the middle of the write
      });
      code = 1;
    } catch (const Cancelled&) {
      code = 0;
    } catch (...) {
      code = 2;
    }
    try {
      beginOutputTransaction();
      commitOutputs();
      code = code ? code : 3;
    } catch (const Cancelled&) {
    }
    _exit(code);
  }
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(slurp(dir + "/a.txt"), "old");
  EXPECT_EQ(temporaries(dir), 0);
}

}  // namespace
}  // namespace vdbscan
