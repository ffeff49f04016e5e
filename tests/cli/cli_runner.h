// Runs the built `vdbscan` binary in a shell and captures its exit status and output.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace vdbscan::test {

struct CliResult {
  int status = -1;  ///< exit status of the command
  std::string out;  ///< stdout
  std::string err;  ///< stderr
};

/// Runs `vdbscan ARGS` (ARGS is shell-quoted by the caller) with stdin closed.
CliResult runCli(const std::string& args);

/// Single-quotes `s` for the shell.
std::string shellQuote(const std::string& s);

/// Parses the JSON file at `path` (a report or a camera file the command wrote); throws when
/// it is missing or not JSON.
nlohmann::json readJson(const std::string& path);

}  // namespace vdbscan::test
