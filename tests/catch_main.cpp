// The one translation unit that builds Catch2's main (slow to compile, so it lives alone).
#define CATCH_CONFIG_MAIN
#include <catch2/catch.hpp>
