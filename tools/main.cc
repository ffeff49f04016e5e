// Entry point of the `vdbscan` command. See tools/command.h and docs/cli.md.
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <opencv2/core.hpp>

#include "command.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/core/memory.h"
#include "vdbscan/core/workspace.h"

namespace vdbscan::cli {

namespace {

std::vector<CommandSpec>& registry() {
  static std::vector<CommandSpec> commands;
  return commands;
}

/// A one-line progress bar on stderr, only when stderr is a terminal and --quiet is off.
class TerminalProgress : public Progress {
 public:
  explicit TerminalProgress(bool enabled) : enabled_(enabled) {}
  void begin(const std::string& stage) override {
    std::lock_guard<std::mutex> lock(mutex_);
    stage_ = stage;
    last_ = -1;
    draw(0.0);
  }
  bool update(double fraction) override {
    if (enabled_ && fraction >= 0 && mutex_.try_lock()) {
      const int percent = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * 100);
      if (percent != last_) draw(fraction);
      mutex_.unlock();
    }
    return Progress::update(fraction);
  }
  void end() override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (enabled_ && !stage_.empty()) std::fprintf(stderr, "\r\033[K");
    stage_.clear();
  }

 private:
  void draw(double fraction) {
    if (!enabled_) return;
    const int percent = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * 100);
    last_ = percent;
    const int width = 30, filled = percent * width / 100;
    std::fprintf(stderr, "\r\033[K%-14s [%s%s] %3d%%", stage_.c_str(), std::string(filled, '#').c_str(),
                 std::string(width - filled, '.').c_str(), percent);
    std::fflush(stderr);
  }
  bool enabled_;
  std::mutex mutex_;
  std::string stage_;
  int last_ = -1;
};

Progress* g_progress = nullptr;

// ---- Signals and exit codes (docs/cli.md, "Signals") ----

extern "C" void onInterrupt(int sig) {
  // The first SIGINT / SIGTERM asks the running work to stop cleanly (cancellation through the
  // Progress) and abandons every write not yet renamed over its target; a second one kills
  // the process (its temporaries are removed by the next write to the same target).
  if (g_progress) g_progress->requestCancel();
  abortWrites();
  std::signal(sig, SIG_DFL);
}

void installSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onInterrupt;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART | SA_RESETHAND;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

/// Every value given on the command line that names an existing path must be a regular file
/// or a folder: a FIFO blocks a reader forever, a device never ends (issue #23 row 13).
void refuseSpecialFiles(const CLI::App& sub) {
  for (const CLI::Option* option : sub.get_options()) {
    for (const std::string& value : option->results()) {
      if (value.empty() || value == "-") continue;
      requireRegularOrFolder(value, option->get_name().empty() ? "" : option->get_name());
    }
  }
}

/// The command names, for "unknown command" and the like.
std::string commandList() {
  std::string list;
  for (const auto& spec : registry()) list += (list.empty() ? "" : ", ") + spec.name;
  return list;
}

}  // namespace

bool registerCommand(CommandSpec spec) {
  registry().push_back(std::move(spec));
  return true;
}

const std::vector<CommandSpec>& registeredCommands() { return registry(); }

void Context::print(const std::string& line) const {
  if (!quiet) std::cout << line << "\n";
}

Timer::Timer(Context& ctx, std::string name)
    : ctx_(ctx), name_(std::move(name)), start_(std::chrono::steady_clock::now()) {}
Timer::~Timer() { ctx_.report["timings_s"][name_] = seconds(); }
double Timer::seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

int runMain(int argc, char** argv) {
  // First, so that a Ctrl-C while the command line is parsed is not the default death either:
  // writes are abandoned and the cancellation is handed to the Progress once there is one.
  installSignalHandlers();
  CLI::App app{"vdbscan " VDBSCAN_VERSION
               " - volumetric reconstruction on one sparse OpenVDB workspace.\n"
               "Turntable photographs, range scans and CT slices in; watertight meshes and reports out.\n"
               "Run 'vdbscan COMMAND --help' for a command's options and an example."};
  app.set_version_flag("--version", std::string("vdbscan ") + VDBSCAN_VERSION);
  app.require_subcommand(1);

  auto& commands = registry();
  std::stable_sort(commands.begin(), commands.end(),
                   [](const CommandSpec& a, const CommandSpec& b) { return a.order < b.order; });

  Context ctx;
  std::string json_path;
  int threads = 0;
  std::string max_memory;
  const CommandSpec* chosen = nullptr;
  for (const auto& spec : commands) {
    CLI::App* sub = app.add_subcommand(spec.name, spec.summary);
    sub->add_option("--threads", threads, "Worker threads (0 = all cores)")->check(kFiniteNonNegative);
    sub->add_flag("--quiet", ctx.quiet, "Print no summary and no progress");
    sub->add_option("--json", json_path, "Also write a machine-readable JSON report to this file");
    // The memory budget (core/memory.h): inputs needing more are refused up front (exit 2).
    sub->add_option("--max-memory", max_memory,
                    "Largest single buffer a reader may allocate, e.g. 512M or 8G (default: 80 % of "
                    "the machine's memory, " +
                        formatBytes(defaultMemoryBudget()) + ")");
    spec.setup(*sub);
    // A command may set a long description (what it does, an example): keep the one-line
    // summary for `vdbscan --help` and show the long text after the options.
    if (sub->get_description() != spec.summary) {
      const std::string details = sub->get_description();
      const std::string footer = sub->get_footer();
      sub->description(spec.summary);
      sub->footer("\n" + details + (footer.empty() ? "" : "\n" + footer));
    }
    sub->callback([&chosen, &spec] { chosen = &spec; });
  }

  if (argc > 1 && argv[1][0] != '-' &&
      std::none_of(commands.begin(), commands.end(),
                   [&](const CommandSpec& spec) { return spec.name == argv[1]; })) {
    std::cerr << "vdbscan: unknown command '" << argv[1] << "'; the commands are: " << commandList()
              << " (vdbscan --help)\n";
    return kExitBadInput;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_name() == "RequiredError" && app.get_subcommands().empty()) {
      std::cerr << "vdbscan: give a command: " << commandList() << " (vdbscan --help)\n";
      return kExitBadInput;
    }
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }
  if (!chosen) return kExitBadInput;
  if (!max_memory.empty()) {
    try {
      setMemoryBudget(parseByteSize(max_memory));
    } catch (const InputError& e) {
      std::cerr << "vdbscan " << chosen->name << ": error: --max-memory: " << e.what() << "\n";
      return kExitBadInput;
    }
  }

  TerminalProgress progress(!ctx.quiet && ::isatty(2));
  ctx.progress = &progress;
  g_progress = &progress;
  if (writesAborted()) progress.requestCancel();  // interrupted before the Progress existed
  ctx.parallelism.threads = threads;
  ctx.report["command"] = chosen->name;
  ctx.report["version"] = VDBSCAN_VERSION;
  ctx.report["inputs"] = nlohmann::json::array();
  ctx.report["outputs"] = nlohmann::json::array();
  ctx.report["parameters"] = nlohmann::json::object();
  ctx.report["timings_s"] = nlohmann::json::object();
  ctx.report["summary"] = nlohmann::json::object();

  const std::string prefix = "vdbscan " + chosen->name + ": ";
  // Every output of the run is committed together at the end, or none (core/atomic_file.h).
  auto fail = [&](int code, const std::string& kind, const std::string& what) {
    progress.end();
    abandonOutputs();
    std::cerr << prefix << kind << what << "\n";
    // The --json report of a failed run says so; it is the only file a failure writes.
    if (!json_path.empty() && code != kExitCancelled) {
      ctx.report["error"] = what;
      ctx.report["exit_status"] = code;
      try {
        writeTextAtomically(json_path, ctx.report.dump(2) + "\n");
      } catch (const std::exception&) {
      }
    }
    return code;
  };
  int status = kExitFailure;
  try {
    refuseSpecialFiles(*app.get_subcommand(chosen->name));
    checkOutputPath(json_path, "--json");
    beginOutputTransaction();
    initializeOpenVDB();
    {
      Timer total(ctx, "total");
      status = runWithThreads(ctx.parallelism, [&] { return chosen->run(ctx); });
    }
    if (status != kExitOk && !(status == kExitFailure && ctx.commit_on_failure)) {
      abandonOutputs();
      ctx.report_copies = {};
      if (!json_path.empty()) {
        ctx.report["exit_status"] = status;
        writeTextAtomically(json_path, ctx.report.dump(2) + "\n");
      }
      return status;
    }
    if (status != kExitOk) ctx.report["exit_status"] = status;
    if (!json_path.empty()) ctx.report_copies.push_back(json_path);
    const std::string text = ctx.report.dump(2) + "\n";
    for (const auto& path : ctx.report_copies) writeTextAtomically(path, text);
    commitOutputs();
  } catch (const Cancelled&) {
    return fail(kExitCancelled, "", "cancelled; no output was written or changed");
  } catch (const WriteError& e) {  // a full disk, a read-only folder: exit 1 (docs/cli.md)
    return fail(kExitFailure, "error: ", e.what());
  } catch (const InputError& e) {
    return fail(kExitBadInput, "error: ", e.what());
  } catch (const IoError& e) {
    return fail(kExitBadInput, "error: ", e.what());
  } catch (const nlohmann::json::exception& e) {
    // A JSON input the reader did not vet; the library names files in its own errors.
    return fail(kExitBadInput, "error: malformed JSON input: ", e.what());
  } catch (const cv::Exception& e) {
    return fail(kExitFailure,
                "failed: OpenCV could not process the input: ", e.err.empty() ? e.what() : e.err);
  } catch (const openvdb::Exception& e) {
    return fail(kExitFailure, "failed: OpenVDB: ", e.what());
  } catch (const std::bad_alloc&) {
    return fail(kExitFailure, "failed: ",
                "out of memory (the input or the options need more memory than the machine has; "
                "reduce --resolution or the input size)");
  } catch (const std::exception& e) {
    return fail(kExitFailure, "failed: ", e.what());
  }
  // A signal that arrived after the outputs were committed changes nothing: the run is done.
  return status;
}

}  // namespace vdbscan::cli

int main(int argc, char** argv) { return vdbscan::cli::runMain(argc, argv); }
