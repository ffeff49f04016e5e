// One progress and cancellation interface for every long loop (STYLE.md habit 4).
//
// Algorithms take a `Progress*` (nullptr means: no reporting, never cancelled). They call
// `begin(stage)` once, `update(fraction)` from any thread about once per block of work (a leaf
// range, a view, a slice), and `end()`. `update` returns false when the caller wants the work
// stopped; the algorithm then throws vdbscan::Cancelled after leaving its outputs untouched.
// The same object adapts to OpenVDB's interrupter concept (start / end / wasInterrupted), so it
// can be handed to openvdb::tools functions directly.
#pragma once

#include <atomic>
#include <string>

namespace vdbscan {

class Progress {
 public:
  virtual ~Progress() = default;

  /// A named stage starts ("carving", "meshing").
  virtual void begin(const std::string& stage) { (void)stage; }
  /// Fraction done of the current stage, in [0, 1]. Thread-safe. Returns false to cancel.
  virtual bool update(double fraction) {
    (void)fraction;
    return !cancelRequested();
  }
  /// The current stage is done.
  virtual void end() {}

  /// Ask the running work to stop (thread-safe, e.g. from a signal handler).
  void requestCancel() { cancel_.store(true); }
  bool cancelRequested() const { return cancel_.load(); }

  // OpenVDB interrupter concept.
  void start(const char* name = nullptr) { begin(name ? name : ""); }
  bool wasInterrupted(int percent = -1) { return !update(percent < 0 ? -1.0 : percent / 100.0); }

 private:
  std::atomic<bool> cancel_{false};
};

/// Throws Cancelled when `progress` says stop after reporting `fraction`. Cheap with nullptr.
void reportOrThrow(Progress* progress, double fraction);

/// begin() on construction, end() on destruction; update() forwards to reportOrThrow.
class ProgressStage {
 public:
  ProgressStage(Progress* progress, const std::string& stage);
  ~ProgressStage();
  ProgressStage(const ProgressStage&) = delete;
  ProgressStage& operator=(const ProgressStage&) = delete;
  void update(double fraction) { reportOrThrow(progress_, fraction); }
  Progress* get() const { return progress_; }

 private:
  Progress* progress_;
};

}  // namespace vdbscan
