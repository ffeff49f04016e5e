// Flags bound to enum fields of a library Options struct: the names, the check and the default
// that --help shows all come from the library's EnumNames table (core/enum_names.h), so a
// command never spells or parses them itself.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "vdbscan/core/enum_names.h"

namespace vdbscan::cli {

/// Adds `name` to `app`, setting `field` to the value a name of E gives; --help shows the
/// names and the field's current value (the library default) as the default.
template <typename E>
CLI::Option* addEnumOption(CLI::App& app, const std::string& name, E& field, const std::string& help) {
  return app
      .add_option_function<std::string>(
          name, [&field](const std::string& text) { field = parseEnum<E>(text); }, help)
      ->check(CLI::IsMember(enumNames<E>()))
      ->default_str(toString(field));
}

}  // namespace vdbscan::cli
