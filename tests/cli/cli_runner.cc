#include "cli/cli_runner.h"

#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "support/test_support.h"
#include "vdbscan/core/atomic_file.h"

namespace vdbscan::test {

nlohmann::json readJson(const std::string& path) { return nlohmann::json::parse(readTextFile(path)); }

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

}  // namespace vdbscan::test
