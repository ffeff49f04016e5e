// Outputs survive being killed (issue #19, "Outputs survive being killed"; docs/cli.md): for
// every command that writes, SIGKILL at several points of a run leaves each target absent, the
// previous complete file or the new complete file, never a partial one; SIGINT during the run
// exits 130 with every previous output unchanged and no temporary file; the temporaries a
// SIGKILL leaves are removed by the next run writing the same targets.
#include <gtest/gtest.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <thread>

#include "cli/cli_runner.h"
#include "support/test_support.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan::test {
namespace {

namespace fs = std::filesystem;

struct Inputs {
  std::string dataset, workspace, raw, chessboard;
};

const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs x;
    const std::string root = tempDir("kill_inputs");
    x.dataset = root + "/ds";
    EXPECT_EQ(
        runCli("simulate turntable --scene torus --views 12 --width 320 --height 240 --focal 400 --out " +
               shellQuote(x.dataset) + " --quiet")
            .status,
        0);
    // A level-set sphere of radius 160 voxels: its mesh is a write of tens of MB.
    x.workspace = root + "/sphere.vdb";
    Workspace ws(1.0);
    ws.insert("sdf",
              openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(160.f, openvdb::Vec3f(0.f), 1.f));
    ws.save(x.workspace);
    // A 96^3 uint8 ball for ct.
    x.raw = root + "/ball.raw";
    const int n = 96;
    std::string raw(std::size_t(n) * n * n, '\0');
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const double r2 = (i - 47.5) * (i - 47.5) + (j - 47.5) * (j - 47.5) + (k - 47.5) * (k - 47.5);
          raw[(std::size_t(k) * n + j) * n + i] = char(r2 <= 40.0 * 40.0 ? 200 : 10);
        }
    std::ofstream(x.raw, std::ios::binary) << raw;
    x.chessboard = dataPath("opencv-chessboard");
    return x;
  }();
  return in;
}

/// One command that writes: its arguments for the previous and the new run (into `out`), and
/// the files both write, relative to `out`.
struct Writer {
  std::string name;
  std::function<std::string(const std::string& out, bool next)> args;
  std::vector<std::string> targets;
};

std::vector<Writer> writers() {
  const Inputs& in = inputs();
  auto Q = [](const std::string& s) { return shellQuote(s); };
  std::vector<Writer> w;
  w.push_back({"mesh",
               [=](const std::string& out, bool next) {
                 return "mesh " + Q(in.workspace) + " --grid sdf --out " + Q(out + "/t.obj") +
                        (next ? "" : " --no-normals");
               },
               {"t.obj"}});
  w.push_back({"hull",
               [=](const std::string& out, bool next) {
                 return "hull " + Q(in.dataset) + " --resolution " + (next ? "256" : "128") + " --out " +
                        Q(out + "/h.vdb") + " --json " + Q(out + "/h.json");
               },
               {"h.vdb"}});
  w.push_back({"reconstruct",
               [=](const std::string& out, bool next) {
                 return "reconstruct " + Q(in.dataset) + " --resolution " + (next ? "128" : "64") +
                        " --out " + Q(out + "/rec");
               },
               {"rec/mesh.ply", "rec/workspace.vdb", "rec/preview.png"}});
  w.push_back({"segment",
               [=](const std::string& out, bool next) {
                 return "segment " + Q(in.dataset) + " --dilate " + (next ? "2" : "0") + " --out " +
                        Q(out + "/m");
               },
               {"m/view_000.png", "m/view_005.png", "m/view_011.png"}});
  w.push_back({"ct",
               [=](const std::string& out, bool next) {
                 return "ct " + Q(in.raw) + " --raw-dims 96,96,96 --raw-type uint8 --spacing 1,1,1 " +
                        // Down-sampled too, so that the histogram differs.
                        (next ? "--background 5 --downsample 2 --threshold 150"
                              : "--background 5 --threshold 100") +
                        " --out " + Q(out + "/c.ply") + " --workspace " + Q(out + "/c.vdb") +
                        " --histogram " + Q(out + "/c.csv");
               },
               {"c.ply", "c.vdb", "c.csv"}});
  w.push_back({"simulate-turntable",
               [=](const std::string& out, bool next) {
                 // Another scene and view count, so that every file differs (view 0 and the ground truth
                 // of one scene are the same for any number of views).
                 return std::string("simulate turntable --width 320 --height 240 --focal 400 --scene ") +
                        (next ? "torus --views 24" : "sphere --views 12") + " --out " + Q(out + "/sim");
               },
               {"sim/view_000.png", "sim/view_011.png", "sim/masks/view_000.png", "sim/cameras.json",
                "sim/ground_truth.ply"}});
  w.push_back({"simulate-ct",
               [=](const std::string& out, bool next) {
                 return std::string("simulate ct --scene sphere --spacing ") +
                        (next ? "0.002,0.002,0.002" : "0.004,0.004,0.004") + " --out " + Q(out + "/s.nrrd");
               },
               {"s.nrrd"}});
  if (!in.chessboard.empty()) {
    std::string images;
    for (const char* n : {"01", "03", "04", "05", "06", "07", "08", "09"})
      images += " " + Q(in.chessboard + "/left" + n + ".jpg");
    w.push_back({"calibrate",
                 [=](const std::string& out, bool next) {
                   return "calibrate" + images + " --board 9x6 --square " + (next ? "25" : "20") + " --out " +
                          Q(out + "/cam.json");
                 },
                 {"cam.json"}});
  }
  return w;
}

/// The bytes of a file, with the random UUID an OpenVDB file carries in its header (bytes 21 to
/// 56: after the magic, the format and library versions and the grid-offsets flag) blanked, so
/// that two writes of the same grids compare equal.
std::string contentOf(const std::string& path) {
  std::string bytes = fileBytes(path);
  if (fs::path(path).extension() == ".vdb" && bytes.size() >= 57) bytes.replace(21, 36, 36, '-');
  return bytes;
}

std::map<std::string, std::string> snapshot(const std::string& out, const std::vector<std::string>& targets) {
  std::map<std::string, std::string> s;
  for (const auto& t : targets)
    s[t] = fs::exists(out + "/" + t) ? contentOf(out + "/" + t) : std::string("<absent>");
  return s;
}

/// True once process `pid` is vdbscan (the shell that started it has exec'ed it; the shell's
/// own handlers do not count) and catches `sig` (/proc/PID/status SigCgt).
bool catches(int pid, int sig) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/" + std::to_string(pid) + "/exe", ec);
  if (ec || exe.filename() != fs::path(VDBSCAN_CLI_PATH).filename()) return false;
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("SigCgt:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> (sig - 1)) & 1;
  }
  return false;
}

/// True once process `pid` has a temporary file under `dir` (older ones may be lying around).
bool writing(const std::string& dir, int pid) {
  const std::string tag = ".tmp" + std::to_string(pid) + "_";
  for (const auto& t : temporariesIn(dir))
    if (t.find(tag) != std::string::npos) return true;
  return false;
}

class KillTest : public ::testing::TestWithParam<int> {};

TEST_P(KillTest, SigkillLeavesCompleteFilesAndSigintLeavesThePrevious) {
  const auto all = writers();
  if (GetParam() >= int(all.size())) GTEST_SKIP() << "no such writer here (calibrate needs VDBSCAN_DATA)";
  const Writer& w = all[GetParam()];
  const std::string dir = tempDir("kill_" + w.name);
  // The new outputs, for reference, and how long the run's work takes: `working` is the part
  // after the program's signal handlers are installed (the loader alone takes a good part of a
  // short run); the SIGINT attempts below are placed in it.
  const std::string ref = dir + "/ref";
  double working = 0;
  {
    CliProcess p(w.args(ref, true) + " --quiet");
    waitUntil(p, [&] { return catches(p.pid(), SIGINT); });
    const auto ready = std::chrono::steady_clock::now();
    const CliResult c = p.wait();
    const auto end = std::chrono::steady_clock::now();
    ASSERT_EQ(c.status, 0) << c.err;
    working = std::chrono::duration<double>(end - ready).count();
  }
  CliResult r;
  const auto fresh = snapshot(ref, w.targets);
  const std::string out = dir + "/out";
  ASSERT_EQ(runCli(w.args(out, false) + " --quiet").status, 0);
  const auto previous = snapshot(out, w.targets);
  for (const auto& t : w.targets) {
    ASSERT_NE(previous.at(t), "<absent>") << t;
    ASSERT_NE(previous.at(t), fresh.at(t)) << t << ": the two runs must differ to tell them apart";
  }

  // SIGKILL at points of the write itself, found from the outputs' temporaries rather than
  // from the clock: the process is stopped (SIGSTOP) as soon as the point is seen, the point is
  // checked again on the frozen process, and only then killed. The points: the first temporary
  // appears; the largest output is half written; every output is complete but not yet renamed
  // (the commit follows at once, so that one may be missed on a fast run). Outputs of a few
  // kilobytes (calibrate's camera file) are written and renamed within microseconds, too fast
  // to stop the process between them; for those the kills land at fractions of the run's work
  // instead.
  std::size_t largest = 0;
  for (std::size_t i = 0; i < w.targets.size(); ++i)
    if (fresh.at(w.targets[i]).size() > fresh.at(w.targets[largest]).size()) largest = i;
  const bool observable = fresh.at(w.targets[largest]).size() >= 64 * 1024;
  const auto tempSize = [&](int pid, const std::string& target) -> long long {
    const fs::path t = fs::path(out) / target;
    const std::string tag = "." + t.filename().string() + ".tmp" + std::to_string(pid) + "_";
    std::error_code ec;
    for (fs::directory_iterator it(t.parent_path(), ec), end; !ec && it != end; it.increment(ec))
      if (it->path().filename().string().rfind(tag, 0) == 0) {
        const auto size = fs::file_size(it->path(), ec);
        return ec ? 0 : (long long)size;
      }
    return -1;
  };
  struct Point {
    const char* name;
    std::function<bool(int pid)> reached;
  };
  std::vector<Point> points = {
      {"first temporary", [&](int pid) { return writing(out, pid); }},
      {"largest output half written",
       [&](int pid) {
         return 2 * tempSize(pid, w.targets[largest]) >= (long long)fresh.at(w.targets[largest]).size();
       }},
      {"every output complete, before the commit",
       [&](int pid) {
         for (const auto& t : w.targets)
           if (tempSize(pid, t) != (long long)fresh.at(t).size()) return false;
         return true;
       }},
  };
  if (!observable) {
    points.clear();
    for (const char* name : {"a quarter of the work", "half of the work", "three quarters of the work"})
      points.push_back({name, [](int) { return true; }});
  }
  int landed = 0;
  for (const Point& point : points) {
    CliProcess p(w.args(out, true) + " --quiet");
    if (observable) {
      waitUntil(p, [&] { return point.reached(p.pid()); });
    } else {
      waitUntil(p, [&] { return catches(p.pid(), SIGINT); });
      const double fraction = 0.25 * double(1 + (&point - points.data()));
      std::this_thread::sleep_for(std::chrono::duration<double>(fraction * working));
    }
    p.signal(SIGSTOP);
    const bool at_point = p.running() && point.reached(p.pid());
    p.signal(SIGKILL);
    p.wait();
    landed += at_point ? 1 : 0;
    const auto now = snapshot(out, w.targets);
    for (const auto& t : w.targets) {
      const std::string& bytes = now.at(t);
      EXPECT_TRUE(bytes == previous.at(t) || bytes == fresh.at(t))
          << w.name << " killed at " << point.name << ": " << t
          << " is neither the previous nor the new file (" << bytes.size() << " bytes, previous "
          << previous.at(t).size() << ", new " << fresh.at(t).size() << ")";
    }
    // Killed with every output complete but none renamed: the previous set is untouched.
    if (observable && at_point && &point == &points.back()) {
      EXPECT_TRUE(now == previous) << w.name << " killed at " << point.name;
    }
    // Back to the previous set for the next kill.
    if (now != previous) {
      ASSERT_EQ(runCli(w.args(out, false) + " --quiet").status, 0);
    }
  }
  // A write of a few milliseconds can pass any one point between two polls; one of the three
  // must land.
  EXPECT_GT(landed, 0) << w.name << ": no kill landed at its point";
  std::cout << "[ kill     ] " << w.name << ": " << landed << " of " << points.size()
            << " kills landed at their point\n";

  // SIGINT during the run (stopped first, so that it lands before the end; the signal during
  // the write itself is Row08 of test_cli_contract.cc). A run whose work is a fraction of a
  // second on a loaded machine can reach its commit before the signal: exit 0 with every output
  // new is what the contract says then (docs/cli.md, "Signals"), so the attempt is repeated
  // earlier in the run, down to right after the handler is installed.
  int interrupted = 0;
  for (double fraction : {0.3, 0.1, 0.0}) {
    CliProcess p(w.args(out, true));
    // Past the loader (a signal before main is the default death, whatever the program does).
    waitUntil(p, [&] { return catches(p.pid(), SIGINT); });
    std::this_thread::sleep_for(std::chrono::duration<double>(fraction * working));
    p.signal(SIGSTOP);
    if (!p.running()) continue;
    p.signal(SIGINT);
    p.signal(SIGCONT);
    const CliResult c = p.wait();
    const auto now = snapshot(out, w.targets);
    if (c.status == 0) {
      EXPECT_TRUE(now == fresh) << w.name << ": exit 0 after SIGINT, but not every output is new";
      ASSERT_EQ(runCli(w.args(out, false) + " --quiet").status, 0);
      continue;
    }
    EXPECT_EQ(c.status, 130) << w.name << ": " << c.err;
    EXPECT_TRUE(now == previous) << w.name << ": SIGINT changed the previous outputs";
    ++interrupted;
    break;
  }
  EXPECT_EQ(interrupted, 1) << w.name << ": no SIGINT landed before the commit";
  // Only the temporaries SIGKILL left may remain; the next run removes them.
  r = runCli(w.args(out, true) + " --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(snapshot(out, w.targets) == fresh) << w.name;
  EXPECT_TRUE(temporariesIn(out).empty()) << w.name << ": " << testing::PrintToString(temporariesIn(out));
}

INSTANTIATE_TEST_SUITE_P(EveryCommandThatWrites, KillTest, ::testing::Range(0, 8));

}  // namespace
}  // namespace vdbscan::test
