#pragma once
// `elemental report DIR`: one self-contained HTML page for a run directory (report/html.hpp).
#include "common.hpp"

#include <elemental/report/html.hpp>

namespace elemental::cli {

inline void register_report(CLI::App& app) {
    auto dir = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    auto* cmd = app.add_subcommand("report", "Write one self-contained HTML page for a run directory");
    cmd->add_option("dir", *dir, "Run directory")->required();
    cmd->add_option("-o,--out", *out, "Output file (default DIR/report.html)");
    cmd->callback([dir, out] {
        if (!fs::is_directory(*dir)) throw io_error("elemental.io.missing", *dir + " is not a directory");
        const fs::path dest = out->empty() ? fs::path(*dir) / "report.html" : fs::path(*out);
        write_file_atomic(dest, render_report(*dir));
        std::cout << dest.string() << "\n";
    });
}

} // namespace elemental::cli
