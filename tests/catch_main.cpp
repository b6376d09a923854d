// The one Catch2 (v2) main of inflatable_tests.
#define CATCH_CONFIG_MAIN
#include <catch2/catch.hpp>
