// `vdbscan bench [SUITE...]`: runs the benchmark suites and prints their tables.
//
// A suite NAME is the Google Benchmark executable bench_NAME (built from benchmarks/bench_NAME.cc
// into <build>/benchmarks/) followed, when present, by the end-to-end peer scripts
// benchmarks/NAME_peers.py / .sh that put other tools beside it in the same run. The command
// only finds, runs and records them; what each suite measures is documented in
// docs/benchmarks.md.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <regex>
#include <thread>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"

#ifndef VDBSCAN_SOURCE_DIR
#define VDBSCAN_SOURCE_DIR ""
#endif

namespace vdbscan::cli {
namespace {

namespace fs = std::filesystem;

struct BenchCommandOptions {
  std::vector<std::string> suites;
  std::string bench_dir;
  std::string peers_dir;
  std::string out;
  std::string filter;
  bool list = false;
  bool no_peers = false;
} opt;

void setup(CLI::App& app) {
  app.description(
      "Run benchmark suites and print their tables (docs/benchmarks.md explains each).\n"
      "A suite NAME is the micro-benchmark executable bench_NAME (Google Benchmark, built\n"
      "with the project into <build>/benchmarks/) and, when present, the peer scripts\n"
      "benchmarks/NAME_peers.py|.sh that run other tools (VTK, scikit-image, Open3D, OpenCV)\n"
      "on the same data in the same run, so that the ratios are taken under equal load.\n"
      "Install the peers with `bash tools/scripts/install-deps.sh --bench`. Benchmarks choose\n"
      "their own thread counts (1 and all cores); --threads does not apply. Run them on a quiet\n"
      "machine: the tables are only comparable within one run.\n"
      "Examples:\n"
      "  vdbscan bench --list\n"
      "  vdbscan bench mesher --out out/bench          # also writes out/bench/mesher.txt\n"
      "  vdbscan bench carve --filter 'Hull.*256' --no-peers");
  app.add_option("SUITE", opt.suites, "Suites to run (default: every suite found)");
  app.add_flag("--list", opt.list, "List the suites found and exit");
  app.add_option("--out", opt.out, "Folder for one NAME.txt per suite with everything it printed");
  app.add_option("--filter", opt.filter, "Regular expression passed to --benchmark_filter");
  app.add_flag("--no-peers", opt.no_peers, "Run only the micro-benchmarks, not the peer scripts");
  app.add_option("--bench-dir", opt.bench_dir,
                 "Folder of the bench_* executables (default: $VDBSCAN_BENCH_DIR, else the "
                 "benchmarks/ folder beside this executable)");
  app.add_option("--peers-dir", opt.peers_dir,
                 "Folder of the *_peers scripts (default: the source tree's benchmarks/)");
}

fs::path executableDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : self.parent_path();
}

fs::path benchDir() {
  if (!opt.bench_dir.empty()) return opt.bench_dir;
  if (const char* env = std::getenv("VDBSCAN_BENCH_DIR"); env && *env) return env;
  return executableDir() / "benchmarks";
}

fs::path peersDir() {
  if (!opt.peers_dir.empty()) return opt.peers_dir;
  return fs::path(VDBSCAN_SOURCE_DIR) / "benchmarks";
}

std::vector<std::string> findSuites(const fs::path& dir) {
  std::vector<std::string> suites;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("bench_", 0) != 0 || !entry.is_regular_file()) continue;
    if (::access(entry.path().c_str(), X_OK) != 0) continue;
    suites.push_back(name.substr(6));
  }
  std::sort(suites.begin(), suites.end());
  return suites;
}

std::vector<fs::path> peerScripts(const std::string& suite) {
  std::vector<fs::path> scripts;
  for (const char* ext : {".py", ".sh"}) {
    const fs::path p = peersDir() / (suite + "_peers" + ext);
    if (fs::is_regular_file(p)) scripts.push_back(p);
  }
  return scripts;
}

std::string shellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// Runs `command` through the shell, echoing its output (stdout and stderr) line by line unless
/// quiet, and appending it to `log`. Returns the exit status (128 + signal when killed).
int runEchoed(const Context& ctx, const std::string& command, std::string* log) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) throw IoError("bench: cannot start: " + command);
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe)) {
    *log += buffer;
    if (!ctx.quiet) {
      std::fputs(buffer, stdout);
      std::fflush(stdout);
    }
  }
  const int status = ::pclose(pipe);
  if (status == -1) return 1;
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

/// "2026-12-14T22:30:00Z, 2 cores, load 1.02": when and under which load a table was taken.
std::string machineLine() {
  char when[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  double load[1] = {0.0};
  const bool has_load = ::getloadavg(load, 1) == 1;
  char text[128];
  std::snprintf(text, sizeof text, "%s, %u cores, load %s", when, std::thread::hardware_concurrency(),
                has_load ? std::to_string(load[0]).substr(0, 4).c_str() : "unknown");
  return text;
}

int run(Context& ctx) {
  const fs::path dir = benchDir();
  const std::vector<std::string> found = findSuites(dir);
  if (found.empty()) {
    throw InputError(dir.string(), 0,
                     "no bench_* executables here; build the project (tools/scripts/build.sh) or "
                     "give --bench-dir");
  }
  if (opt.list) {
    for (const auto& s : found) {
      std::string line = s;
      for (const auto& p : peerScripts(s)) line += "  + " + p.filename().string();
      ctx.print(line);
    }
    ctx.report["summary"]["suites"] = found;
    return kExitOk;
  }
  const std::vector<std::string> suites = opt.suites.empty() ? found : opt.suites;
  for (const auto& s : suites) {
    if (std::find(found.begin(), found.end(), s) == found.end()) {
      std::string known;
      for (const auto& f : found) known += (known.empty() ? "" : ", ") + f;
      throw InputError(s, 0, "no such benchmark suite (known: " + known + ")");
    }
  }
  if (!opt.filter.empty()) {
    // Google Benchmark compiles the filter with std::regex (extended grammar) and, when it
    // cannot, prints a warning and runs nothing with exit status 0: refuse it here instead.
    try {
      const std::regex compiled(opt.filter, std::regex::extended);
      (void)compiled;
    } catch (const std::regex_error& e) {
      throw InputError("--filter '" + opt.filter + "': not a valid regular expression (" + e.what() + ")");
    }
  }
  if (!opt.out.empty()) makeDirectories(opt.out);
  ctx.report["parameters"] = {
      {"suites", suites}, {"filter", opt.filter}, {"peers", !opt.no_peers}, {"bench_dir", dir.string()}};

  int failures = 0;
  for (std::size_t i = 0; i < suites.size(); ++i) {
    const std::string& s = suites[i];
    ctx.progress->begin("bench " + s);
    const auto start = std::chrono::steady_clock::now();
    std::string log;
    std::string command = shellQuote((dir / ("bench_" + s)).string()) + " --benchmark_counters_tabular=true";
    if (!opt.filter.empty()) command += " --benchmark_filter=" + shellQuote(opt.filter);
    const std::string header = "== suite " + s + ": " + machineLine() + "\n";
    log += header;
    if (!ctx.quiet) std::fputs(header.c_str(), stdout);
    int status = runEchoed(ctx, command, &log);
    nlohmann::json peers = nlohmann::json::array();
    if (!opt.no_peers && status == 0) {
      for (const auto& script : peerScripts(s)) {
        const std::string line = "-- peers: " + script.filename().string() + "\n";
        log += line;
        if (!ctx.quiet) std::fputs(line.c_str(), stdout);
        const std::string interpreter = script.extension() == ".py" ? "/usr/bin/python3 " : "bash ";
        const int peer_status = runEchoed(ctx, interpreter + shellQuote(script.string()), &log);
        peers.push_back({{"script", script.string()}, {"exit_status", peer_status}});
        if (peer_status != 0) status = peer_status;
        if (peer_status == 130 || peer_status == 128 + SIGINT) break;
      }
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ctx.progress->end();
    if (status != 0) ++failures;
    nlohmann::json entry = {{"suite", s}, {"exit_status", status}, {"seconds", seconds}, {"peers", peers}};
    if (!opt.out.empty()) {
      const std::string path = (fs::path(opt.out) / (s + ".txt")).string();
      writeTextAtomically(path, log);
      ctx.addOutput(path);
      entry["output"] = path;
    }
    ctx.report["summary"]["suites"].push_back(entry);
    ctx.report["timings_s"][s] = seconds;
    if (status == 128 + SIGINT || status == 130 || ctx.progress->cancelRequested()) {
      throw Cancelled();
    }
    if (status != 0)
      std::fprintf(stderr, "vdbscan bench: suite %s failed (exit status %d)\n", s.c_str(), status);
  }
  ctx.report["summary"]["failed"] = failures;
  return failures == 0 ? kExitOk : kExitFailure;
}

const bool registered =
    registerCommand({"bench", "Run the benchmark suites and print their tables", 95, setup, run});

}  // namespace
}  // namespace vdbscan::cli
