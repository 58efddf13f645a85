// One table of names per enum, read both ways: EnumName(e) for files and messages, ParseEnum for
// input (a scenario field, a file's field, a flag).  A choice is parsed once, where it enters, and
// is an enum everywhere after; its spelling lives only in its table.
//
// An enum takes part by specialising EnumNames beside its declaration:
//   template <> struct EnumNames<TruthModel> {
//     static constexpr std::array<std::pair<TruthModel, const char*>, 2> kTable = {{
//         {TruthModel::kHcw, "hcw"}, {TruthModel::kTwoBody, "two-body"}}};
//   };
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/error.h"

namespace rcvs {

template <class E>
struct EnumNames;  // specialised per enum with `static constexpr std::array<std::pair<E, const char*>, N> kTable`

/// The name of `e` in its table ("" for a value the table lacks, which a test of each table rules out).
template <class E>
std::string_view EnumName(E e) {
  for (const auto& [value, name] : EnumNames<E>::kTable)
    if (value == e) return name;
  return "";
}

/// Every name of E, in table order.
template <class E>
std::vector<std::string> EnumNameList() {
  std::vector<std::string> out;
  for (const auto& entry : EnumNames<E>::kTable) out.emplace_back(entry.second);
  return out;
}

/// The allowed names as text: "\"a\", \"b\" or \"c\"".
template <class E>
std::string EnumChoicesText() {
  std::string s;
  const auto& table = EnumNames<E>::kTable;
  for (size_t i = 0; i < table.size(); ++i) {
    s += std::string(i == 0 ? "" : (i + 1 == table.size() ? " or " : ", ")) + "\"" + table[i].second + "\"";
  }
  return s;
}

/// The value named `text`; nullopt when no entry has that name.
template <class E>
std::optional<E> TryParseEnum(std::string_view text) {
  for (const auto& [value, name] : EnumNames<E>::kTable)
    if (text == name) return value;
  return std::nullopt;
}

/// The value named `text`; InputError "<field>: '<text>' is not one of ..." otherwise.
template <class E>
E ParseEnum(std::string_view text, const std::string& field) {
  if (auto v = TryParseEnum<E>(text)) return *v;
  throw InputError(field + ": '" + std::string(text) + "' is not one of " + EnumChoicesText<E>());
}

}  // namespace rcvs
