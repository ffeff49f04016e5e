#include "vdbscan/core/error.h"

namespace vdbscan {

namespace {
std::string located(const std::string& file, int line, const std::string& what) {
  std::string s = file;
  if (line > 0) s += ":" + std::to_string(line);
  return s + ": " + what;
}
}  // namespace

InputError::InputError(const std::string& file, int line, const std::string& what)
    : Error(located(file, line, what)) {}

}  // namespace vdbscan
