// Error policy of the whole library (STYLE.md habit 3): bad input raises a typed exception
// derived from vdbscan::Error; internal invariants use assert; the library never prints and
// never exits. The command line maps InputError and IoError to exit status 2, WriteError (an
// IoError) and anything else to 1.
#pragma once

#include <stdexcept>
#include <string>

namespace vdbscan {

/// Base of every exception the library throws on purpose.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

/// Input that cannot be used: a malformed file, inconsistent sizes, an option out of range.
/// The message names the file (and line, where there is one) and the problem.
class InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(what) {}
  /// "FILE:LINE: WHAT" (line omitted when 0).
  InputError(const std::string& file, int line, const std::string& what);
};

/// A file or folder that cannot be opened, read or written.
class IoError : public Error {
 public:
  explicit IoError(const std::string& what) : Error(what) {}
};

/// An output that cannot be written although the input and the options were fine: the disk is
/// full, the folder is read-only, a rename failed. The command line maps it to exit status 1
/// (docs/cli.md, "A full disk"); an output path that cannot be used at all (a folder, a parent
/// that is a file) is an InputError, found before the work.
class WriteError : public IoError {
 public:
  explicit WriteError(const std::string& what) : IoError(what) {}
};

/// Long work stopped because its Progress asked for it (see core/progress.h).
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

}  // namespace vdbscan
