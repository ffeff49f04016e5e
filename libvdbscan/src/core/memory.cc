#include "vdbscan/core/memory.h"

#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {
std::atomic<std::uint64_t> g_budget{0};  // 0 = default
}  // namespace

std::uint64_t defaultMemoryBudget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page = ::sysconf(_SC_PAGESIZE);
  const std::uint64_t physical =
      pages > 0 && page > 0 ? std::uint64_t(pages) * std::uint64_t(page) : std::uint64_t(4) << 30;
  return std::max<std::uint64_t>(std::uint64_t(256) << 20, physical / 10 * 8);
}

std::uint64_t memoryBudget() {
  const std::uint64_t b = g_budget.load();
  return b ? b : defaultMemoryBudget();
}

void setMemoryBudget(std::uint64_t bytes) { g_budget.store(bytes); }

void checkAllocation(std::uint64_t bytes, const std::string& what, const std::string& hint) {
  const std::uint64_t budget = memoryBudget();
  if (bytes <= budget) return;
  throw InputError(what + " would need " + formatBytes(bytes) + ", more than the memory budget of " +
                   formatBytes(budget) + " (--max-memory)" + (hint.empty() ? "" : "; " + hint));
}

std::uint64_t checkedProduct(std::initializer_list<std::uint64_t> factors, const std::string& what) {
  std::uint64_t p = 1;
  for (std::uint64_t f : factors) {
    if (f != 0 && p > std::numeric_limits<std::uint64_t>::max() / f)
      throw InputError(what + ": the size does not fit in 64 bits");
    p *= f;
  }
  return p;
}

std::uint64_t parseByteSize(const std::string& text) {
  const char* s = text.c_str();
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || !std::isfinite(v) || v < 0 || std::isspace(static_cast<unsigned char>(*s)))
    throw InputError("memory size '" + text + "': expected a number with an optional unit (e.g. 512M, 2G)");
  std::string unit(end);
  for (char& c : unit) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (unit.size() == 2 && unit[1] == 'B') unit.pop_back();
  if (unit == "IB") unit.clear();
  double scale = 1;
  if (unit.empty() || unit == "B") {
    scale = 1;
  } else if (unit == "K") {
    scale = 1024.0;
  } else if (unit == "M") {
    scale = 1024.0 * 1024;
  } else if (unit == "G") {
    scale = 1024.0 * 1024 * 1024;
  } else if (unit == "T") {
    scale = 1024.0 * 1024 * 1024 * 1024;
  } else {
    throw InputError("memory size '" + text + "': unknown unit (use k, M, G or T)");
  }
  const double bytes = v * scale;
  if (!(bytes < 1.8e19)) throw InputError("memory size '" + text + "' is too large");
  if (bytes < 1) throw InputError("memory size '" + text + "' must be at least one byte");
  return static_cast<std::uint64_t>(bytes);
}

std::string formatBytes(std::uint64_t bytes) {
  static const char* const units[] = {"KB", "MB", "GB", "TB", "PB", "EB"};
  if (bytes < 1024) return std::to_string(bytes) + (bytes == 1 ? " byte" : " bytes");
  double v = double(bytes) / 1024.0;
  int u = 0;
  while (v >= 1024.0 && u < 5) {
    v /= 1024.0;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %s", v, units[u]);
  return buf;
}

ScopedMemoryBudget::ScopedMemoryBudget(std::uint64_t bytes) : previous_(g_budget.load()) {
  setMemoryBudget(bytes);
}
ScopedMemoryBudget::~ScopedMemoryBudget() { g_budget.store(previous_); }

}  // namespace vdbscan
