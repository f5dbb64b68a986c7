#pragma once
// A private XDG_CACHE_HOME for the test program, so compiled feature modules never land in the
// user's cache: made at start-up, removed at exit. One per process (an inline variable), however
// many units the program holds: the units of a grouped test program (tests/CMakeLists.txt,
// ELEMENTAL_TEST_UNITY) then agree on where the cache is.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace elemental::test {

struct temp_cache {
    std::string dir;
    temp_cache() {
        char t[] = "/tmp/elemental_test_cache.XXXXXX";
        dir = ::mkdtemp(t);
        ::setenv("XDG_CACHE_HOME", dir.c_str(), 1);
    }
    ~temp_cache() {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
    }
    temp_cache(const temp_cache&) = delete;
    temp_cache& operator=(const temp_cache&) = delete;
};

inline const temp_cache the_cache;

} // namespace elemental::test
