// The `vdbscan` command's plumbing: every subcommand lives in its own tools/cmd_*.cc, registers
// itself with registerCommand(), parses its flags into an Options struct, calls one library
// entry point and records what it did in the Context's report. main.cc does the rest: common
// flags, the progress bar, Ctrl-C, the JSON report, and exit codes (CLI.md).
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vdbscan/core/enum_names.h"
#include "vdbscan/core/parallel.h"
#include "vdbscan/core/progress.h"

namespace vdbscan::cli {

/// What a running subcommand can use and must fill in.
struct Context {
  Parallelism parallelism;       ///< from --threads
  bool quiet = false;            ///< from --quiet: print no summary
  Progress* progress = nullptr;  ///< progress bar on stderr (or silent); never null
  /// The --json report: main sets `command` and `version`; the command fills `inputs`,
  /// `outputs`, `parameters`, `summary`; `timings_s` is filled by Timer.
  nlohmann::json report = nlohmann::json::object();

  /// Prints a line of the human summary on stdout unless --quiet.
  void print(const std::string& line) const;
  void addInput(const std::string& path) { report["inputs"].push_back(path); }
  void addOutput(const std::string& path) { report["outputs"].push_back(path); }
  /// Asks main to write the final report (the same as --json, total time included) to `path`
  /// too, atomically, after the command returns successfully; listed as an output.
  void writeReportTo(const std::string& path) {
    report_copies.push_back(path);
    addOutput(path);
  }
  std::vector<std::string> report_copies;
  /// Set by a command whose outputs are complete but describe a failed result (a registration
  /// that did not converge): main commits them although the command returns 1, so that the
  /// user can read why. Any other non-zero status abandons every output.
  bool commit_on_failure = false;
};

/// Records the wall time of a stage into report["timings_s"][name] when it goes out of scope.
class Timer {
 public:
  Timer(Context& ctx, std::string name);
  ~Timer();
  double seconds() const;

 private:
  Context& ctx_;
  std::string name_;
  std::chrono::steady_clock::time_point start_;
};

struct CommandSpec {
  std::string name;
  std::string summary;                   ///< one line for `vdbscan --help`
  int order = 100;                       ///< position in the help listing
  std::function<void(CLI::App&)> setup;  ///< adds the command's own flags and help text
  std::function<int(Context&)> run;      ///< returns the exit status (0 on success)
};

/// A flag naming a value of E (EnumNames<E>), bound to `value` (an Options field): checked at
/// parse time against `allowed` (default: every name), `value`'s name at setup (the library's
/// default) shown as the default.
template <typename E>
CLI::Option* addEnumOption(CLI::App& app, const std::string& name, E& value, const std::string& help,
                           const std::vector<std::string>& allowed = enumNames<E>()) {
  return app
      .add_option_function<std::string>(
          name, [&value](const std::string& text) { value = parseEnum<E>(text); }, help)
      ->check(CLI::IsMember(allowed))
      ->default_str(toString(value));
}

/// The files of a result folder (`reconstruct`, `fuse`: ../shared/CLI.md), as paths in `dir`.
struct ResultFolder {
  explicit ResultFolder(const std::string& dir)
      : mesh(in(dir, "mesh.ply")),
        workspace(in(dir, "workspace.vdb")),
        preview(in(dir, "preview.png")),
        report(in(dir, "report.json")) {}
  std::string mesh, workspace, preview, report;

 private:
  static std::string in(const std::string& dir, const char* name) {
    return (std::filesystem::path(dir) / name).string();
  }
};

/// Number checks for flags. CLI11's PositiveNumber / NonNegativeNumber accept inf and print
/// their bound (DBL_MAX) as 309 digits; these refuse inf and NaN and say "a finite number > 0".
inline CLI::Validator finiteNumber(bool allow_zero) {
  return CLI::Validator(
      [allow_zero](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        const bool ok =
            end != text.c_str() && *end == '\0' && std::isfinite(v) && (allow_zero ? v >= 0 : v > 0);
        if (ok) return "";
        return std::string("must be a finite number ") + (allow_zero ? ">= 0" : "> 0") + ", got '" + text +
               "'";
      },
      allow_zero ? "NUMBER>=0" : "NUMBER>0");
}
inline const CLI::Validator kFinitePositive = finiteNumber(false);
inline const CLI::Validator kFiniteNonNegative = finiteNumber(true);

/// Called from a static initialiser in each cmd_*.cc. Returns true.
bool registerCommand(CommandSpec spec);
const std::vector<CommandSpec>& registeredCommands();

/// Exit codes of the contract (CLI.md).
constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitCancelled = 130;

}  // namespace vdbscan::cli
