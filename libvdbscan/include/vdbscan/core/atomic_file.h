// Writes that never leave a half-written file behind: write to a temporary file in the same
// folder, then rename over the target (POSIX rename is atomic within a file system).
//
// Output sets: while an output transaction is open (the command line opens one per run), a
// finished temporary file is not renamed at once; every output of the run is renamed over its
// target together at commitOutputs(), after the last one is complete, or none is (the
// temporaries are removed). A run that is stopped or fails therefore leaves every previous
// output as it was, and a run that succeeds replaces them all.
//
// Temporary files are named `.NAME.tmpPID_N` beside the target NAME. A process killed outright
// (SIGKILL, power loss) cannot remove its own; the next write to the same target removes those
// whose process no longer exists.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace vdbscan {

/// Creates the parent folders of `path`, calls `write(tmp_path)` to produce the content in a
/// temporary file beside `path`, then renames it to `path` (inside an output transaction: at
/// commitOutputs()). If `write` throws, the temporary file is removed, `path` is untouched and
/// the exception propagates. When abortWrites() was called before the rename, the temporary
/// file is removed and Cancelled is thrown. Throws InputError when `path` is a folder, IoError
/// when the folder cannot be created or the file cannot be written.
void writeFileAtomically(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write);

/// Convenience: writes `content` bytes atomically.
void writeTextAtomically(const std::string& path, const std::string& content);

/// Reads a whole file; throws IoError naming the file when it cannot be read, InputError when
/// it is not a regular file (a folder, a FIFO, a device).
std::string readTextFile(const std::string& path);

/// Creates a folder and its parents; throws IoError naming it on failure.
void makeDirectories(const std::string& path);

/// Throws InputError naming `path` (and `what`, e.g. "--out") when it exists and is neither a
/// regular file nor a folder: a FIFO would block a reader forever, a device never ends.
void requireRegularOrFolder(const std::string& path, const std::string& what = "");

/// Checks, before any work, that `path` can become an output file: it is not a folder, no
/// parent is a file, and the nearest existing parent folder is writable. InputError naming
/// `path` (and `what`) otherwise.
void checkOutputPath(const std::string& path, const std::string& what = "");

/// The same for an output folder: `path` is a folder or does not exist, no parent is a file,
/// and the nearest existing folder is writable.
void checkOutputFolder(const std::string& path, const std::string& what = "");

/// Removes the temporary files beside `target` (`.NAME.tmpPID_N`, files or folders) left by
/// processes that no longer exist. Returns how many were removed. Called by every write.
int removeStaleTemporaries(const std::string& target);

// ---- Output transactions (one per process; the command line opens it) ----

/// From now on, finished writes wait for commitOutputs(). Throws std::logic_error when one is
/// already open.
void beginOutputTransaction();
/// True between beginOutputTransaction() and commitOutputs() / abandonOutputs().
bool outputTransactionOpen();
/// Inside a transaction: `path` (a file a previous run wrote) is removed at commit unless this
/// run writes it; outside one it is removed now. Used to drop stale members of an output set.
void removeAtCommit(const std::string& path);
/// Renames every finished temporary file over its target and performs the removals, then
/// closes the transaction. Every target is checked first (InputError when one has become a
/// folder; nothing is renamed then); Cancelled when abortWrites() was called (nothing is
/// renamed, the temporaries are removed). Returns the targets written.
std::vector<std::string> commitOutputs();
/// Removes every temporary file of the transaction, touches no target, closes it. Safe to
/// call when none is open.
void abandonOutputs() noexcept;

// ---- Signals ----

/// Async-signal-safe: every write that has not been renamed yet is abandoned (its temporary
/// removed, Cancelled thrown), and commitOutputs() refuses to rename. Called by the command
/// line's SIGINT / SIGTERM handler.
void abortWrites() noexcept;
/// True once abortWrites() was called.
bool writesAborted() noexcept;

}  // namespace vdbscan
