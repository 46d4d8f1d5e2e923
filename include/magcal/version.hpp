// magcal: the version, in this one place (CMakeLists.txt and pyproject.toml
// read it from here).
#pragma once

#define MAGCAL_VERSION_MAJOR 0
#define MAGCAL_VERSION_MINOR 3
#define MAGCAL_VERSION_PATCH 0
#define MAGCAL_VERSION_STRING "0.3.0"

namespace magcal {
namespace detail {
#define MAGCAL_DETAIL_STR2(x) #x
#define MAGCAL_DETAIL_STR(x) MAGCAL_DETAIL_STR2(x)
constexpr bool same_text(const char* a, const char* b) {
  return *a == *b && (*a == '\0' || same_text(a + 1, b + 1));
}
static_assert(same_text(MAGCAL_VERSION_STRING, MAGCAL_DETAIL_STR(MAGCAL_VERSION_MAJOR) "." MAGCAL_DETAIL_STR(
                                                   MAGCAL_VERSION_MINOR) "." MAGCAL_DETAIL_STR(MAGCAL_VERSION_PATCH)),
              "MAGCAL_VERSION_STRING must spell MAJOR.MINOR.PATCH");
}  // namespace detail
}  // namespace magcal
