#pragma once
/// \file
/// The content-addressed module cache: `$XDG_CACHE_HOME/elemental` (default
/// `~/.cache/elemental`), laid out as
///
///     include/<hash>/elemental/feature_api.hpp(.gch)   the API header (and its precompiled form)
///                                                      per (compiler, flags, header text)
///     modules/<sha256>.so                              a compiled module
///     modules/<sha256>.cpp                             the translation unit it was built from
///     compilers/<hash>.txt                             a compiler's identity (version, -march)
///     tmp/<unique>/                                    private build directories
///
/// The key of a module is the SHA-256 of (ABI version, compiler identity, flags, API header,
/// translation unit). Every file appears by `rename` from a private temporary on the same file
/// system, so a reader sees a complete file or none, and two processes compiling the same source
/// at once both produce a complete module (the second rename replaces the first with identical
/// bytes). Nothing is written outside this directory.
#include <elemental/util/error.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>

namespace elemental {

/// The cache root: `override_dir` if given, else $XDG_CACHE_HOME/elemental, else
/// $HOME/.cache/elemental (the XDG base-directory rules).
inline std::filesystem::path module_cache_dir(const std::string& override_dir = {}) {
    if (!override_dir.empty()) return override_dir;
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x != nullptr && *x == '/') return std::filesystem::path(x) / "elemental";
    if (const char* h = std::getenv("HOME"); h != nullptr && *h != 0)
        return std::filesystem::path(h) / ".cache" / "elemental";
    throw io_error("elemental.io.cache_dir", "neither XDG_CACHE_HOME nor HOME is set; set one, or pass jit.cache_dir");
}

/// A private, uniquely named directory under `<cache>/tmp`, removed with everything in it when
/// the object dies (also on exceptions).
class scratch_dir {
public:
    explicit scratch_dir(const std::filesystem::path& cache_root, const std::string& hint = "build") {
        static std::atomic<unsigned> counter{0};
        const auto base = cache_root / "tmp";
        std::error_code ec;
        std::filesystem::create_directories(base, ec);
        if (ec) throw io_error("elemental.io.cache_dir", "cannot create " + base.string() + ": " + ec.message());
        for (int attempt = 0; attempt < 100; ++attempt) {
            const auto p = base / (hint + "." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1)) +
                                   "." + std::to_string(std::chrono::steady_clock::now().time_since_epoch().count() % 1000000));
            if (std::filesystem::create_directory(p, ec)) {
                path_ = p;
                return;
            }
        }
        throw io_error("elemental.io.cache_dir", "cannot create a build directory under " + base.string());
    }
    scratch_dir(const scratch_dir&) = delete;
    scratch_dir& operator=(const scratch_dir&) = delete;
    ~scratch_dir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }

private:
    std::filesystem::path path_;
};

/// Removes build directories that a killed process left in `<cache>/tmp` (older than an hour,
/// so a concurrent build is never touched).
inline void remove_stale_scratch(const std::filesystem::path& cache_root) {
    std::error_code ec;
    const auto base = cache_root / "tmp";
    if (!std::filesystem::exists(base, ec)) return;
    const auto now = std::filesystem::file_time_type::clock::now();
    for (auto it = std::filesystem::directory_iterator(base, ec); !ec && it != std::filesystem::directory_iterator();
         it.increment(ec)) {
        std::error_code e2;
        const auto t = it->last_write_time(e2);
        if (!e2 && now - t > std::chrono::hours(1)) std::filesystem::remove_all(it->path(), e2);
    }
}

/// Moves `from` over `to` atomically (same file system), creating `to`'s directory. The content
/// is flushed first, so a crash of the machine cannot leave a renamed but empty module.
inline void install_file(const std::filesystem::path& from, const std::filesystem::path& to) {
    if (const int fd = ::open(from.c_str(), O_RDONLY | O_CLOEXEC); fd >= 0) {
        ::fsync(fd);
        ::close(fd);
    }
    std::error_code ec;
    std::filesystem::create_directories(to.parent_path(), ec);
    if (::rename(from.c_str(), to.c_str()) != 0)
        throw io_error("elemental.io.write", "cannot move " + from.filename().string() + " into " + to.string() + ": " +
                                                 std::strerror(errno));
}

} // namespace elemental
