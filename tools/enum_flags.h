// Flags bound to library enums: the accepted names are the enum's EnumNames table
// (core/enum_names.h), the default --help shows is the bound field's value (the library's
// default when the field belongs to a default-constructed Options struct).
#pragma once

#include <CLI/CLI.hpp>

#include <map>
#include <string>

#include "vdbscan/core/enum_names.h"

namespace vdbscan::cli {

/// Adds `name` to `app`, parsed into `value` by its EnumNames; the description is followed by
/// the names ("(classic | sb)").
template <typename E>
CLI::Option* addEnumOption(CLI::App& app, const std::string& name, E& value, const std::string& description) {
  std::map<std::string, E> names;
  for (const auto& entry : EnumNames<E>::table) names.emplace(entry.second, entry.first);
  return app.add_option(name, value, description + " (" + enumNameList<E>(" | ") + ")")
      ->transform(CLI::CheckedTransformer(names))
      ->default_str(toString(value));
}

}  // namespace vdbscan::cli
