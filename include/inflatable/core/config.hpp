// Configuration files: JSON objects merged over built-in defaults and checked against a rule table.
// Every problem (unknown key, wrong type, value out of range, bad choice) is collected and reported at
// once, with its JSON path, in one Error(Config).
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace inflatable {

using Json = nlohmann::json;

struct ConfigRule {
  enum class Type { Number, Integer, Boolean, String, NumberArray, IntegerArray };
  std::string path;  // JSON pointer, e.g. "/physics/pressure_mpa"
  Type type = Type::Number;
  double min = -1e300, max = 1e300;
  bool min_exclusive = false;
  std::vector<std::string> choices;  // for strings (empty = any)
  std::string doc;                   // one line, with units
};

// Merge `user` over `defaults` (objects recursively; other values replace), check the result, and return
// the fully resolved config. `source` names the config file in messages.
Json resolve_config(const Json& defaults, const Json& user, const std::vector<ConfigRule>& rules,
                    const std::string& source);

// Read a JSON file; throws Error(Config) naming the file and the parse error's position.
Json read_json_file(const std::string& path, bool is_config = true);

// Markdown table of the rules (for docs).
std::string config_rules_markdown(const Json& defaults, const std::vector<ConfigRule>& rules);

}  // namespace inflatable
