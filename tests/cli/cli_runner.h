// Runs the built `vdbscan` binary in a shell and captures its exit status and output.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace vdbscan::test {

struct CliResult {
  int status = -1;  ///< exit status of the command
  std::string out;  ///< stdout
  std::string err;  ///< stderr
};

/// Runs `vdbscan ARGS` (ARGS is shell-quoted by the caller) with stdin closed.
CliResult runCli(const std::string& args);

/// A `vdbscan` process running in the background (for signals and kill tests).
class CliProcess {
 public:
  /// Starts `vdbscan ARGS` (shell-quoted by the caller), stdin closed, output captured.
  explicit CliProcess(const std::string& args);
  ~CliProcess();  ///< kills (SIGKILL) and reaps the process when it still runs
  CliProcess(const CliProcess&) = delete;
  CliProcess& operator=(const CliProcess&) = delete;

  int pid() const { return pid_; }
  /// Sends `sig` to the process (no effect once it was reaped).
  void signal(int sig) const;
  /// True while the process has not exited (reaps it when it has).
  bool running();
  /// Waits at most `timeout_s`; on timeout kills it (SIGKILL) and returns status -2. Otherwise
  /// `status` is the exit status, or -1 when a signal ended it; `peak_rss_kb` its peak memory.
  CliResult wait(double timeout_s = 300);
  long peak_rss_kb = 0;
  bool timed_out = false;

 private:
  int pid_ = -1;
  bool reaped_ = false;
  int raw_status_ = 0;
  std::string out_, err_;
};

/// Polls every millisecond until `ready()` is true or the process ends or `timeout_s` passes.
/// Returns ready().
bool waitUntil(CliProcess& p, const std::function<bool()>& ready, double timeout_s = 120);

/// The names in `dir` that are temporary files of an atomic write (".NAME.tmpPID_N").
std::vector<std::string> temporariesIn(const std::string& dir);

/// The bytes of a file, "" when absent.
std::string fileBytes(const std::string& path);

/// Single-quotes `s` for the shell.
std::string shellQuote(const std::string& s);

/// Parses the JSON file at `path` (a report or a camera file the command wrote); throws when
/// it is missing or not JSON.
nlohmann::json readJson(const std::string& path);

/// The DATA object (layers, lines, centre) embedded in a view.html the command wrote
/// (docs/viewer.md); throws when the file is missing or holds none.
nlohmann::json viewPageData(const std::string& path);

}  // namespace vdbscan::test
