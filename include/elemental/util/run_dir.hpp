#pragma once
/// \file
/// A run directory (DESIGN.md, "Runs, results, reliability"): every file is written atomically,
/// and a unit of work counts as done only when its final file exists, so a killed run resumes
/// from its last completed unit.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace elemental {

class run_dir {
public:
    run_dir() = default;
    explicit run_dir(std::filesystem::path root) : root_(std::move(root)) { std::filesystem::create_directories(root_); }

    [[nodiscard]] const std::filesystem::path& root() const { return root_; }
    [[nodiscard]] std::filesystem::path path(const std::string& rel) const { return root_ / rel; }
    [[nodiscard]] bool exists(const std::string& rel) const { return std::filesystem::exists(root_ / rel); }

    void write(const std::string& rel, std::string_view text) const { write_file_atomic(root_ / rel, text); }
    void write_json(const std::string& rel, const json& j) const { write(rel, j.dump(2) + "\n"); }
    [[nodiscard]] std::string read(const std::string& rel) const { return read_file(root_ / rel); }
    [[nodiscard]] json read_json(const std::string& rel) const { return read_json_file(root_ / rel); }

    /// Removes the temporaries of atomic writes that a killed process left behind (a run
    /// directory has one writer at a time, so at start-up every temporary is stale).
    void remove_stale_temporaries() const {
        std::error_code ec;
        std::vector<std::filesystem::path> stale;
        for (auto it = std::filesystem::recursive_directory_iterator(root_, ec); !ec && it != std::filesystem::recursive_directory_iterator();
             it.increment(ec))
            if (it->is_regular_file() && it->path().filename().string().find(".tmp.") != std::string::npos) stale.push_back(it->path());
        for (const auto& p : stale) std::filesystem::remove(p, ec);
    }

    /// Appends one line to a JSON-lines log (rewritten atomically: logs here are small).
    void append_line(const std::string& rel, const std::string& line) const {
        std::string old = exists(rel) ? read(rel) : std::string();
        write(rel, old + line + "\n");
    }

private:
    std::filesystem::path root_;
};

} // namespace elemental
