// Entry point of the `vdbscan` command. See tools/command.h and docs/cli.md.
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <mutex>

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

extern "C" void onInterrupt(int) {
  // First Ctrl-C asks the running work to stop cleanly; a second one kills the process.
  if (g_progress) g_progress->requestCancel();
  std::signal(SIGINT, SIG_DFL);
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
    sub->add_option("--threads", threads, "Worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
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
  std::signal(SIGINT, onInterrupt);
  ctx.parallelism.threads = threads;
  ctx.report["command"] = chosen->name;
  ctx.report["version"] = VDBSCAN_VERSION;
  ctx.report["inputs"] = nlohmann::json::array();
  ctx.report["outputs"] = nlohmann::json::array();
  ctx.report["parameters"] = nlohmann::json::object();
  ctx.report["timings_s"] = nlohmann::json::object();
  ctx.report["summary"] = nlohmann::json::object();

  const std::string prefix = "vdbscan " + chosen->name + ": ";
  int status = kExitFailure;
  try {
    initializeOpenVDB();
    Timer total(ctx, "total");
    status = runWithThreads(ctx.parallelism, [&] { return chosen->run(ctx); });
  } catch (const Cancelled&) {
    progress.end();
    std::cerr << prefix << "cancelled; nothing was written for the unfinished step\n";
    return kExitCancelled;
  } catch (const InputError& e) {
    progress.end();
    std::cerr << prefix << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const IoError& e) {
    progress.end();
    std::cerr << prefix << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    progress.end();
    std::cerr << prefix << "failed: " << e.what() << "\n";
    return kExitFailure;
  }
  if (status == kExitOk && !json_path.empty()) ctx.report_copies.push_back(json_path);
  if (status != kExitOk && !json_path.empty()) ctx.report_copies = {json_path};
  const std::string text = ctx.report.dump(2) + "\n";
  for (const auto& path : ctx.report_copies) {
    try {
      writeTextAtomically(path, text);
    } catch (const std::exception& e) {
      std::cerr << prefix << "error: " << e.what() << "\n";
      return kExitBadInput;
    }
  }
  return status;
}

}  // namespace vdbscan::cli

int main(int argc, char** argv) { return vdbscan::cli::runMain(argc, argv); }
