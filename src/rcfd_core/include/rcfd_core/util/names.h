// rcfd_core: one table per enumeration that has names in configs, bundles and command lines, so
// that an enumeration's printing and its parsing cannot drift apart.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

namespace rcfd {

template <typename E>
struct NamedValue {
  E value;
  const char* name;
};

/// v's name in the table ("?" for a value the table lacks)
template <typename E, std::size_t N>
const char* name_in(const NamedValue<E> (&table)[N], E v) {
  for (const auto& t : table)
    if (t.value == v) return t.name;
  return "?";
}

/// the table's names as a sentence: "a, b or c"
template <typename E, std::size_t N>
std::string names_of(const NamedValue<E> (&table)[N]) {
  std::string s;
  for (std::size_t i = 0; i < N; ++i) s += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(table[i].name);
  return s;
}

/// the value named `name`; throws std::invalid_argument "what: 'name', expected a, b or c" (no
/// "what: " when what is empty)
template <typename E, std::size_t N>
E value_named(const NamedValue<E> (&table)[N], const std::string& name, const std::string& what = "") {
  for (const auto& t : table)
    if (name == t.name) return t.value;
  throw std::invalid_argument((what.empty() ? "" : what + ": ") + "'" + name + "', expected " + names_of(table));
}

}  // namespace rcfd
