#include "cli/cli_runner.h"

#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"

namespace vdbscan::test {

nlohmann::json readJson(const std::string& path) { return nlohmann::json::parse(readTextFile(path)); }

nlohmann::json viewPageData(const std::string& path) {
  const std::string html = readTextFile(path), key = "var DATA = ";
  const auto at = html.find(key);
  if (at == std::string::npos) throw std::runtime_error(path + ": no DATA");
  const auto end = html.find(";\n", at);
  return nlohmann::json::parse(html.substr(at + key.size(), end - at - key.size()));
}

std::string shellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

CliResult runCli(const std::string& args) {
  const std::string dir = tempDir("cli");
  const std::string out = dir + "/stdout", err = dir + "/stderr";
  const std::string cmd =
      shellQuote(VDBSCAN_CLI_PATH) + " " + args + " </dev/null >" + shellQuote(out) + " 2>" + shellQuote(err);
  const int raw = std::system(cmd.c_str());
  CliResult r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

namespace {
std::string slurpFile(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

std::string fileBytes(const std::string& path) { return slurpFile(path); }

CliProcess::CliProcess(const std::string& args) {
  const std::string dir = tempDir("cli");
  out_ = dir + "/stdout";
  err_ = dir + "/stderr";
  // exec: the shell becomes vdbscan, so that signals reach it and wait4 measures it.
  const std::string cmd = "exec " + shellQuote(VDBSCAN_CLI_PATH) + " " + args + " </dev/null >" +
                          shellQuote(out_) + " 2>" + shellQuote(err_);
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  pid_t pid = -1;
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char* const*>(argv), environ) != 0) pid = -1;
  pid_ = pid;
}

CliProcess::~CliProcess() {
  if (pid_ > 0 && !reaped_) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &raw_status_, 0);
  }
}

void CliProcess::signal(int sig) const {
  if (pid_ > 0 && !reaped_) ::kill(pid_, sig);
}

bool CliProcess::running() {
  if (pid_ <= 0 || reaped_) return false;
  struct rusage ru {};
  const pid_t r = ::wait4(pid_, &raw_status_, WNOHANG, &ru);
  if (r == pid_) {
    reaped_ = true;
    peak_rss_kb = ru.ru_maxrss;
    return false;
  }
  return true;
}

CliResult CliProcess::wait(double timeout_s) {
  CliResult r;
  const auto start = std::chrono::steady_clock::now();
  while (running()) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout_s) {
      ::kill(pid_, SIGKILL);
      struct rusage ru {};
      ::wait4(pid_, &raw_status_, 0, &ru);
      reaped_ = true;
      timed_out = true;
      peak_rss_kb = ru.ru_maxrss;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  r.status = timed_out ? -2 : WIFEXITED(raw_status_) ? WEXITSTATUS(raw_status_) : -1;
  r.out = slurpFile(out_);
  r.err = slurpFile(err_);
  return r;
}

bool waitUntil(CliProcess& p, const std::function<bool()>& ready, double timeout_s) {
  const auto start = std::chrono::steady_clock::now();
  while (!ready()) {
    if (!p.running()) return ready();
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout_s)
      return false;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  return true;
}

std::vector<std::string> temporariesIn(const std::string& dir) {
  std::vector<std::string> found;
  std::error_code ec;
  for (std::filesystem::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() > 1 && name[0] == '.' && name.find(".tmp") != std::string::npos) {
      found.push_back(it->path().string());
    }
  }
  return found;
}

}  // namespace vdbscan::test
