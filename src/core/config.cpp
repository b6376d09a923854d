#include "inflatable/core/config.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "inflatable/core/error.hpp"

namespace inflatable {

namespace {
void merge(Json& base, const Json& over) {
  for (auto it = over.begin(); it != over.end(); ++it) {
    if (base.contains(it.key()) && base[it.key()].is_object() && it.value().is_object())
      merge(base[it.key()], it.value());
    else
      base[it.key()] = it.value();
  }
}

void unknown_keys(const Json& defaults, const Json& user, const std::string& path, std::vector<std::string>& out) {
  if (!user.is_object()) return;
  for (auto it = user.begin(); it != user.end(); ++it) {
    const std::string p = path + "/" + it.key();
    if (!defaults.is_object() || !defaults.contains(it.key())) {
      out.push_back(p + ": unknown key");
      continue;
    }
    if (defaults[it.key()].is_object()) {
      if (!it.value().is_object())
        out.push_back(p + ": must be an object");
      else
        unknown_keys(defaults[it.key()], it.value(), p, out);
    }
  }
}

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void check_number(const Json& v, const ConfigRule& r, const std::string& path, bool integer,
                  std::vector<std::string>& out) {
  if (!v.is_number() || (integer && !v.is_number_integer())) {
    out.push_back(path + ": must be " + (integer ? "an integer" : "a number"));
    return;
  }
  const double d = v.get<double>();
  if (!std::isfinite(d)) {
    out.push_back(path + ": must be finite");
    return;
  }
  if (r.min_exclusive ? !(d > r.min) : !(d >= r.min))
    out.push_back(path + ": " + fmt(d) + " must be " + (r.min_exclusive ? "> " : ">= ") + fmt(r.min));
  else if (!(d <= r.max))
    out.push_back(path + ": " + fmt(d) + " must be <= " + fmt(r.max));
}
}  // namespace

Json resolve_config(const Json& defaults, const Json& user, const std::vector<ConfigRule>& rules,
                    const std::string& source) {
  std::vector<std::string> problems;
  if (!user.is_null() && !user.is_object()) throw_config(source + ": the config must be a JSON object");
  unknown_keys(defaults, user, "", problems);
  Json cfg = defaults;
  if (user.is_object()) merge(cfg, user);
  for (const ConfigRule& r : rules) {
    const Json::json_pointer ptr(r.path);
    if (!cfg.contains(ptr)) {
      problems.push_back(r.path + ": missing");
      continue;
    }
    const Json& v = cfg.at(ptr);
    switch (r.type) {
      case ConfigRule::Type::Number: check_number(v, r, r.path, false, problems); break;
      case ConfigRule::Type::Integer: check_number(v, r, r.path, true, problems); break;
      case ConfigRule::Type::Boolean:
        if (!v.is_boolean()) problems.push_back(r.path + ": must be true or false");
        break;
      case ConfigRule::Type::String:
        if (!v.is_string()) {
          problems.push_back(r.path + ": must be a string");
        } else if (!r.choices.empty()) {
          bool ok = false;
          std::string all;
          for (const auto& c : r.choices) {
            ok = ok || v.get<std::string>() == c;
            all += (all.empty() ? "" : ", ") + c;
          }
          if (!ok) problems.push_back(r.path + ": '" + v.get<std::string>() + "' is not one of " + all);
        }
        break;
      case ConfigRule::Type::NumberArray:
      case ConfigRule::Type::IntegerArray:
        if (!v.is_array()) {
          problems.push_back(r.path + ": must be an array");
        } else {
          for (std::size_t i = 0; i < v.size(); ++i)
            check_number(v[i], r, r.path + "/" + std::to_string(i), r.type == ConfigRule::Type::IntegerArray,
                         problems);
        }
        break;
    }
  }
  if (!problems.empty()) {
    std::string msg = source + ": " + std::to_string(problems.size()) + " config problem" +
                      (problems.size() > 1 ? "s" : "") + ": ";
    for (std::size_t i = 0; i < problems.size(); ++i) msg += (i ? "; " : "") + problems[i];
    throw_config(msg);
  }
  return cfg;
}

Json read_json_file(const std::string& path, bool is_config) {
  std::ifstream in(path);
  if (!in) throw Error(is_config ? ErrorKind::Config : ErrorKind::Input, path + ": cannot open file");
  try {
    return Json::parse(in);
  } catch (const Json::parse_error& e) {
    std::string what = e.what();
    throw Error(is_config ? ErrorKind::Config : ErrorKind::Input,
                path + ": invalid JSON at byte " + std::to_string(e.byte) + " (" + what.substr(what.find(':') + 2) + ")");
  }
}

std::string config_rules_markdown(const Json& defaults, const std::vector<ConfigRule>& rules) {
  std::ostringstream s;
  s << "| key | default | allowed | meaning |\n|---|---|---|---|\n";
  for (const auto& r : rules) {
    std::string allowed;
    if (!r.choices.empty()) {
      for (const auto& c : r.choices) allowed += (allowed.empty() ? "" : ", ") + c;
    } else if (r.type == ConfigRule::Type::Number || r.type == ConfigRule::Type::Integer ||
               r.type == ConfigRule::Type::NumberArray || r.type == ConfigRule::Type::IntegerArray) {
      allowed = (r.min_exclusive ? "> " : ">= ") + fmt(r.min);
      if (r.max < 1e300) allowed += ", <= " + fmt(r.max);
    }
    s << "| `" << r.path.substr(1) << "` | `" << defaults.at(Json::json_pointer(r.path)).dump() << "` | " << allowed
      << " | " << r.doc << " |\n";
  }
  return s.str();
}

}  // namespace inflatable
