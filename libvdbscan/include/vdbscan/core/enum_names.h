// One way to name the values of an enum that the command line, reports and files use: a table
// per enum, and toString / parseEnum over it (the library parses, the tools do not).
//
//   enum class ThresholdMethod { Otsu, MomentPreserving };
//   template <> struct EnumNames<ThresholdMethod> {
//     static constexpr const char* what = "threshold method";
//     static constexpr std::pair<ThresholdMethod, const char*> table[] = {
//         {ThresholdMethod::Otsu, "otsu"}, {ThresholdMethod::MomentPreserving, "mpm"}};
//   };
//
// toString(ThresholdMethod::Otsu) == "otsu"; parseEnum<ThresholdMethod>("mpm"); an unknown
// name is an InputError that lists the choices: "unknown threshold method 'x' (one of: otsu,
// mpm)". Names are lower case with '-' between words; parsing is case-sensitive.
#pragma once

#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "vdbscan/core/error.h"

namespace vdbscan {

/// Specialise for each named enum (see the file comment).
template <typename E>
struct EnumNames;

/// The names of E's values in table order.
template <typename E>
std::vector<std::string> enumNames() {
  std::vector<std::string> out;
  for (const auto& entry : EnumNames<E>::table) out.emplace_back(entry.second);
  return out;
}

/// "a, b, c": the names for help texts and messages.
template <typename E>
std::string enumNameList(const char* separator = ", ") {
  std::string out;
  for (const auto& entry : EnumNames<E>::table) {
    if (!out.empty()) out += separator;
    out += entry.second;
  }
  return out;
}

/// The name of `value`; "?" for a value missing from the table (a programming error).
template <typename E, typename = decltype(EnumNames<E>::table)>
std::string toString(E value) {
  for (const auto& entry : EnumNames<E>::table)
    if (entry.first == value) return entry.second;
  return "?";
}

/// The value named `text`; InputError naming the kind of value and the choices otherwise.
template <typename E>
E parseEnum(const std::string& text) {
  for (const auto& entry : EnumNames<E>::table)
    if (text == entry.second) return entry.first;
  throw InputError(std::string("unknown ") + EnumNames<E>::what + " '" + text +
                   "' (one of: " + enumNameList<E>() + ")");
}

}  // namespace vdbscan
