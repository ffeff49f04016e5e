// The memory budget: every reader and every dense scratch buffer asks before it allocates, so
// that an input needing more memory than allowed is refused up front with a message that says
// how much it would need (exit 2 on the command line), instead of the process being killed or
// std::bad_alloc surfacing half-way.
//
// The budget is process-wide (one setting, `--max-memory` on the command line) rather than a
// field of every Options struct: it bounds the process, not one call, and readers deep inside
// an entry point must see it without every signature carrying it. Default: 80 % of the
// machine's physical memory. A budget is a per-request bound (each single allocation is
// checked), not an accounting of everything live.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>

namespace vdbscan {

/// Bytes one request may use; the default until setMemoryBudget is called.
std::uint64_t memoryBudget();
/// Physical memory of the machine x 0.8 (at least 256 MiB).
std::uint64_t defaultMemoryBudget();
/// Sets the budget (0 restores the default). Not for concurrent use with running work.
void setMemoryBudget(std::uint64_t bytes);

/// Throws InputError when `bytes` exceeds the budget: "<what> would need 80.0 GB, more than
/// the memory budget of 19.2 GB (--max-memory)<; hint>". `what` names the file and the buffer.
void checkAllocation(std::uint64_t bytes, const std::string& what, const std::string& hint = "");

/// The product of `factors`; InputError naming `what` when it does not fit in 64 bits.
std::uint64_t checkedProduct(std::initializer_list<std::uint64_t> factors, const std::string& what);

/// "512M", "1G", "1.5GB", "2048" (bytes), "64k": binary units (k = 1024). InputError otherwise.
std::uint64_t parseByteSize(const std::string& text);
/// "1.5 GB", "512 MB", "300 bytes" (binary units, one decimal).
std::string formatBytes(std::uint64_t bytes);

/// Sets the budget for the lifetime of the object, then restores the previous one (tests).
class ScopedMemoryBudget {
 public:
  explicit ScopedMemoryBudget(std::uint64_t bytes);
  ~ScopedMemoryBudget();
  ScopedMemoryBudget(const ScopedMemoryBudget&) = delete;
  ScopedMemoryBudget& operator=(const ScopedMemoryBudget&) = delete;

 private:
  std::uint64_t previous_;
};

}  // namespace vdbscan
