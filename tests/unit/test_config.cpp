// Config resolution: defaults file in sync with the program, all problems reported at once.
#include <catch2/catch.hpp>
#include <fstream>

#include "inflatable/core/error.hpp"
#include "inflatable/flatten/flatten.hpp"
#include "inflatable/simulate/simulate.hpp"
#include "inflatable/trace/trace.hpp"

using namespace inflatable;

TEST_CASE("configs/defaults.json lists exactly the built-in simulate defaults", "[config]") {
  const Json file = read_json_file(std::string(INFLATABLE_SOURCE_DIR) + "/configs/defaults.json");
  CHECK(file == simulate::default_config());
}

TEST_CASE("configs/flatten_defaults.json lists exactly the built-in flatten defaults", "[config]") {
  const Json file = read_json_file(std::string(INFLATABLE_SOURCE_DIR) + "/configs/flatten_defaults.json");
  CHECK(file == flatten::default_config());
}

TEST_CASE("configs/trace_defaults.json lists exactly the built-in trace defaults", "[config]") {
  const Json file = read_json_file(std::string(INFLATABLE_SOURCE_DIR) + "/configs/trace_defaults.json");
  CHECK(file == trace::default_config());
}

TEST_CASE("config problems are reported together with their JSON paths", "[config]") {
  const Json user = Json::parse(R"({"physics": {"pressure_mpa": -1, "bogus": 1}, "newton": {"max_iterations": 2.5},
                                    "boundary": {"mode": "glued"}, "extra": {}})");
  try {
    resolve_config(simulate::default_config(), user, simulate::config_rules(), "c.json");
    FAIL("no error");
  } catch (const Error& e) {
    const std::string m = e.what();
    CHECK(e.kind() == ErrorKind::Config);
    CHECK(m.find("c.json") == 0);
    CHECK(m.find("/physics/bogus: unknown key") != std::string::npos);
    CHECK(m.find("/extra: unknown key") != std::string::npos);
    CHECK(m.find("/physics/pressure_mpa: -1 must be > 0") != std::string::npos);
    CHECK(m.find("/newton/max_iterations: must be an integer") != std::string::npos);
    CHECK(m.find("/boundary/mode: 'glued' is not one of") != std::string::npos);
    CHECK(m.find('\n') == std::string::npos);
  }
  const Json ok = resolve_config(simulate::default_config(), Json::parse(R"({"physics": {"pressure_mpa": 0.05}})"),
                                 simulate::config_rules(), "c.json");
  CHECK(ok["physics"]["pressure_mpa"].get<double>() == 0.05);
  CHECK(ok["physics"]["thickness_mm"].get<double>() == 0.075);
}
