// Runs the built `vdbscan` binary in a shell and captures its exit status and output.
#pragma once

#include <string>

namespace vdbscan::test {

struct CliResult {
  int status = -1;    ///< exit status of the command
  std::string out;    ///< stdout
  std::string err;    ///< stderr
};

/// Runs `vdbscan ARGS` (ARGS is shell-quoted by the caller) with stdin closed.
CliResult runCli(const std::string& args);

/// Single-quotes `s` for the shell.
std::string shellQuote(const std::string& s);

}  // namespace vdbscan::test
