#include "vdbscan/core/atomic_file.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace fs = std::filesystem;

namespace {

// Lock-free, so that a signal handler may set it.
std::atomic<bool> g_aborted{false};
static_assert(std::atomic<bool>::is_always_lock_free, "abortWrites() must be async-signal-safe");

/// The open output transaction: finished temporaries by target, removals, folders created.
struct Transaction {
  std::mutex mutex;
  bool open = false;
  std::map<std::string, std::string> pending;  ///< target -> finished temporary file
  std::vector<std::string> removals;           ///< stale members of an output set
  std::vector<std::string> created_folders;    ///< removed again on abandon when still empty
};

Transaction& transaction() {
  static Transaction t;
  return t;
}

std::string withWhat(const std::string& path, const std::string& what) {
  return what.empty() ? path : path + " (" + what + ")";
}

const char* kindOf(const fs::file_status& st) {
  switch (st.type()) {
    case fs::file_type::fifo:
      return "a FIFO";
    case fs::file_type::socket:
      return "a socket";
    case fs::file_type::character:
      return "a character device";
    case fs::file_type::block:
      return "a block device";
    default:
      return "not a regular file";
  }
}

/// The pid in `name` when it is a temporary of `target_name` (".TARGET.tmpPID_N"), else 0.
long temporaryOwner(const std::string& name, const std::string& target_name) {
  const std::string prefix = "." + target_name + ".tmp";
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return 0;
  std::size_t i = prefix.size();
  long pid = 0;
  const std::size_t digits = i;
  while (i < name.size() && name[i] >= '0' && name[i] <= '9' && i - digits < 10)
    pid = pid * 10 + (name[i++] - '0');
  if (i == digits || i >= name.size() || name[i] != '_') return 0;
  return pid;
}

bool processGone(long pid) { return pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH; }

}  // namespace

void makeDirectories(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return;
  // The folders this call creates, outermost first, so that an abandoned transaction can
  // remove them again when they stayed empty.
  std::vector<std::string> missing;
  for (fs::path p = fs::path(path); !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    missing.push_back(p.string());
    if (p == p.parent_path()) break;
  }
  fs::create_directories(path, ec);
  if (ec && !fs::is_directory(path)) {
    throw IoError(path + ": cannot create folder: " + ec.message());
  }
  Transaction& t = transaction();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (t.open) t.created_folders.insert(t.created_folders.end(), missing.rbegin(), missing.rend());
}

void requireRegularOrFolder(const std::string& path, const std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return;
  if (fs::is_regular_file(st) || fs::is_directory(st)) return;
  throw InputError(withWhat(path, what) + ": " + kindOf(st) +
                   ", not a regular file or folder; vdbscan reads and writes regular files only");
}

void checkOutputPath(const std::string& path, const std::string& what) {
  if (path.empty()) return;
  std::error_code ec;
  const fs::path target(path);
  if (fs::is_directory(target, ec)) {
    throw InputError(withWhat(path, what) + ": is a folder; give a file name");
  }
  requireRegularOrFolder(path, what);
  fs::path parent = target.parent_path();
  if (parent.empty()) parent = ".";
  while (!fs::exists(parent, ec) && parent.has_parent_path() && parent != parent.parent_path()) {
    parent = parent.parent_path();
  }
  if (fs::exists(parent, ec) && !fs::is_directory(parent, ec)) {
    throw InputError(withWhat(path, what) + ": " + parent.string() + " is a file, not a folder");
  }
  if (fs::is_directory(parent, ec) && ::access(parent.c_str(), W_OK | X_OK) != 0) {
    throw InputError(withWhat(path, what) + ": the folder " + parent.string() +
                     " is not writable: " + std::strerror(errno));
  }
}

void checkOutputFolder(const std::string& path, const std::string& what) {
  if (path.empty()) return;
  std::error_code ec;
  if (fs::exists(path, ec) && !fs::is_directory(path, ec)) {
    throw InputError(withWhat(path, what) + ": exists and is not a folder");
  }
  fs::path parent(path);
  while (!fs::exists(parent, ec) && parent.has_parent_path() && parent != parent.parent_path()) {
    parent = parent.parent_path();
  }
  if (!fs::exists(parent, ec)) parent = ".";
  if (!fs::is_directory(parent, ec)) {
    throw InputError(withWhat(path, what) + ": " + parent.string() + " is a file, not a folder");
  }
  if (::access(parent.c_str(), W_OK | X_OK) != 0) {
    throw InputError(withWhat(path, what) + ": the folder " + parent.string() +
                     " is not writable: " + std::strerror(errno));
  }
}

int removeStaleTemporaries(const std::string& target) {
  const fs::path t(target);
  const std::string name = t.filename().string();
  if (name.empty()) return 0;
  const fs::path dir = t.has_parent_path() ? t.parent_path() : fs::path(".");
  std::error_code ec;
  int removed = 0;
  fs::directory_iterator it(dir, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    const long pid = temporaryOwner(it->path().filename().string(), name);
    if (pid == 0 || pid == ::getpid() || !processGone(pid)) continue;
    std::error_code rm;
    if (fs::remove_all(it->path(), rm) > 0) ++removed;
  }
  return removed;
}

void writeFileAtomically(const std::string& path,
                         const std::function<void(const std::string& tmp_path)>& write) {
  const fs::path target(path);
  std::error_code ec;
  if (fs::is_directory(target, ec)) throw InputError(path + ": is a folder; cannot write a file there");
  requireRegularOrFolder(path);
  if (target.has_parent_path()) makeDirectories(target.parent_path().string());
  removeStaleTemporaries(path);
  if (writesAborted()) throw Cancelled();
  // Unique per process and call, in the target's folder so that rename stays on one device.
  static std::atomic<unsigned> counter{0};
  const std::string tmp = (target.has_parent_path() ? target.parent_path() / "" : fs::path()).string() + "." +
                          target.filename().string() + ".tmp" + std::to_string(::getpid()) + "_" +
                          std::to_string(counter++);
  try {
    write(tmp);
  } catch (const WriteError&) {
    fs::remove(tmp, ec);
    throw;
  } catch (const IoError& e) {
    // Whatever the writer could not write is a write failure (exit 1), not bad input.
    fs::remove(tmp, ec);
    throw WriteError(e.what());
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  // A signal arrived while the content was being produced: the target stays as it was.
  if (writesAborted()) {
    fs::remove(tmp, ec);
    throw Cancelled();
  }
  {
    Transaction& t = transaction();
    std::lock_guard<std::mutex> lock(t.mutex);
    if (t.open) {
      auto [it, inserted] = t.pending.emplace(path, tmp);
      if (!inserted) {  // written twice in one run: the last content counts
        fs::remove(it->second, ec);
        it->second = tmp;
      }
      return;
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    throw WriteError(path + ": cannot write: " + why);
  }
}

void writeTextAtomically(const std::string& path, const std::string& content) {
  writeFileAtomically(path, [&](const std::string& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw WriteError(path + ": cannot open for writing: " + std::strerror(errno));
    const std::size_t n = std::fwrite(content.data(), 1, content.size(), f);
    const int write_errno = n == content.size() ? 0 : errno;
    const int close_failed = std::fclose(f);
    const int close_errno = errno;
    if (n != content.size() || close_failed != 0) {
      const int e = write_errno ? write_errno : close_errno;
      throw WriteError(path + ": write failed: " + (e ? std::strerror(e) : "short write"));
    }
  });
}

std::string readTextFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not a file");
  requireRegularOrFolder(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot be read");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void beginOutputTransaction() {
  Transaction& t = transaction();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (t.open) throw std::logic_error("beginOutputTransaction: a transaction is already open");
  t.open = true;
  t.pending.clear();
  t.removals.clear();
  t.created_folders.clear();
}

bool outputTransactionOpen() {
  Transaction& t = transaction();
  std::lock_guard<std::mutex> lock(t.mutex);
  return t.open;
}

void removeAtCommit(const std::string& path) {
  Transaction& t = transaction();
  {
    std::lock_guard<std::mutex> lock(t.mutex);
    if (t.open) {
      t.removals.push_back(path);
      return;
    }
  }
  std::error_code ec;
  fs::remove(path, ec);
}

std::vector<std::string> commitOutputs() {
  Transaction& t = transaction();
  std::unique_lock<std::mutex> lock(t.mutex);
  if (!t.open) throw std::logic_error("commitOutputs: no transaction is open");
  if (writesAborted()) {
    lock.unlock();
    abandonOutputs();
    throw Cancelled();
  }
  std::error_code ec;
  for (const auto& [target, tmp] : t.pending) {
    if (fs::is_directory(target, ec)) {
      // abandonOutputs() clears `pending`, which `target` refers into: build the message first.
      const InputError error(target + ": is a folder; cannot write a file there (nothing was written)");
      lock.unlock();
      abandonOutputs();
      throw error;
    }
  }
  std::vector<std::string> written;
  for (auto it = t.pending.begin(); it != t.pending.end();) {
    fs::rename(it->second, it->first, ec);
    if (ec) {
      const std::string message = it->first + ": cannot write: " + ec.message();
      lock.unlock();
      abandonOutputs();
      throw WriteError(message);
    }
    written.push_back(it->first);
    it = t.pending.erase(it);
  }
  const std::set<std::string> kept(written.begin(), written.end());
  for (const auto& path : t.removals) {
    if (!kept.count(path)) fs::remove(path, ec);
  }
  t.open = false;
  t.removals.clear();
  t.created_folders.clear();
  return written;
}

void abandonOutputs() noexcept {
  Transaction& t = transaction();
  std::lock_guard<std::mutex> lock(t.mutex);
  std::error_code ec;
  for (const auto& kv : t.pending) fs::remove(kv.second, ec);
  // Innermost first; only folders that stayed empty (nothing of anyone else in them).
  for (auto it = t.created_folders.rbegin(); it != t.created_folders.rend(); ++it) {
    if (fs::is_directory(*it, ec) && fs::is_empty(*it, ec)) fs::remove(*it, ec);
  }
  t.pending.clear();
  t.removals.clear();
  t.created_folders.clear();
  t.open = false;
}

void abortWrites() noexcept { g_aborted.store(true); }

bool writesAborted() noexcept { return g_aborted.load(); }

}  // namespace vdbscan
