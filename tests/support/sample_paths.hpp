#pragma once
#include <string>

namespace inflatable::testing {
inline std::string shared_data(const std::string& name) { return std::string(INFLATABLE_SHARED_DATA) + "/" + name; }
inline std::string sample(const std::string& name) { return std::string(INFLATABLE_SOURCE_DIR) + "/samples/" + name; }
}  // namespace inflatable::testing
