// Flags bound to library enums, shared by every command: the names are the enum's EnumNames
// table (core/enum_names.h), the default --help shows is the bound field's value (the
// library's default when the field belongs to a default-constructed Options struct).
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "vdbscan/core/enum_names.h"

namespace vdbscan::cli {

/// A flag naming a value of E (EnumNames<E>), bound to `value`: checked at parse time against
/// `allowed` (default: every name), `value`'s name shown as the default.
template <typename E>
CLI::Option* addEnumOption(CLI::App& app, const std::string& name, E& value, const std::string& help,
                           const std::vector<std::string>& allowed = enumNames<E>()) {
  return app.add_option_function<std::string>(name, [&value](const std::string& text) { value = parseEnum<E>(text); },
                                              help)
      ->check(CLI::IsMember(allowed))
      ->default_str(toString(value));
}

}  // namespace vdbscan::cli
