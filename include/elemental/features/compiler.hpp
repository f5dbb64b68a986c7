#pragma once
/// \file
/// The compiler driver: the system `g++` (path configurable) builds a module from a model's
/// source, `-std=c++20 -O2 -fPIC -shared` plus a few flags that keep modules small, unloadable
/// and quick to build (listed in `module_flags`), with the include path limited to a private
/// copy of the API header in the cache. Its output is trimmed to what a model can act on.
///
/// Speed: a module's translation unit parses only <elemental/feature_api.hpp>, and that header is
/// precompiled once per (compiler, flags, header text) into the cache beside its private copy,
/// which brings a cold compile from ~0.4 s to ~0.2 s on the reference machine. `-march=native`
/// is used when `jit_options::march_native` is on (the default, matching a host built with
/// ELEMENTAL_NATIVE), so module and host code are equally vectorised; the resolved CPU name is
/// part of the cache key, so a cache shared between different machines stays correct.
#include <elemental/features/cache.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>
#include <elemental/features/process.hpp>
#include <elemental/features/sandbox.hpp>
#include <elemental/util/sha256.hpp>
#include <elemental/features/text.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace elemental {

/// Settings of the JIT path (config section "jit").
struct jit_options {
    std::string compiler = "g++";       ///< the C++ compiler, looked up in PATH unless absolute
    bool march_native = true;           ///< build modules with -march=native
    bool precompiled_header = true;     ///< precompile the API header into the cache
    std::string cache_dir;              ///< empty: $XDG_CACHE_HOME/elemental or ~/.cache/elemental
    double compile_timeout_seconds = 30; ///< the compiler is killed after this
    sandbox_limits probe{};             ///< limits of the probe's child process (and of the module's worker)
    /// Where usable modules run: a sandboxed worker process (a crash on a state the probe never
    /// saw fails only its candidate) or, by explicit choice, the host process itself.
    module_isolation isolation = module_isolation::process;
    std::string api_header;             ///< empty: the feature_api.hpp next to this header

    static jit_options from_json(const json& j) {
        jit_options o;
        config_reader r(j, "jit");
        o.compiler = r.string("compiler", o.compiler);
        o.march_native = r.boolean("march_native", o.march_native);
        o.precompiled_header = r.boolean("precompiled_header", o.precompiled_header);
        o.cache_dir = r.string("cache_dir", o.cache_dir);
        o.compile_timeout_seconds = r.number("compile_timeout_seconds", o.compile_timeout_seconds, 1.0, 3600.0);
        o.probe.cpu_seconds = r.number("probe_cpu_seconds", o.probe.cpu_seconds, 1.0, 3600.0);
        o.probe.wall_seconds = r.number("probe_wall_seconds", o.probe.wall_seconds, 0.1, 3600.0);
        o.probe.memory_mb = r.number<std::size_t>("probe_memory_mb", o.probe.memory_mb, 16, 1 << 20);
        o.probe.seccomp = r.boolean("probe_seccomp", o.probe.seccomp);
        o.isolation = r.string("isolation", "process", {"process", "in_process"}) == "process" ? module_isolation::process
                                                                                           : module_isolation::in_process;
        r.finish();
        return o;
    }
};

/// What a compile produced.
struct compile_result {
    std::filesystem::path module_path; ///< the cached .so (empty on failure)
    diagnostic diag;                   ///< compile.* diagnostic on failure
    std::string key;                   ///< SHA-256 content address
    bool cache_hit = false;
    double seconds = 0;
    [[nodiscard]] bool ok() const noexcept { return diag.ok(); }
};


/// Compiler output trimmed for a re-prompt: the first `max_errors` errors, each with its source
/// line, caret and up to two notes, plus the "In function" line that locates them; no include
/// chains, no host paths. `wrapper_error` is set when the first error lies in the generated
/// wrapper (the model's function is missing or has the wrong signature).
inline std::string trim_compiler_output(std::string_view raw, const std::vector<std::string>& hide, int max_errors = 3,
                                        bool* wrapper_error = nullptr) {
    std::vector<std::string> lines;
    for (std::size_t p = 0; p < raw.size();) {
        std::size_t e = raw.find('\n', p);
        if (e == std::string_view::npos) e = raw.size();
        lines.push_back(detail::strip_paths(raw.substr(p, e - p), hide));
        p = e + 1;
    }
    std::string out, context;
    int errors = 0, notes = 0, out_lines = 0;
    bool keeping = false, first = true;
    auto emit = [&](const std::string& l) {
        if (out_lines >= 60 || out.size() > 4000) return;
        out += l;
        out += '\n';
        ++out_lines;
    };
    for (const auto& l : lines) {
        if (l.empty()) continue;
        const bool continuation = l[0] == ' ' || l[0] == '\t';
        if (continuation) {
            if (keeping) emit(l);
            continue;
        }
        if (l.rfind("In file included from", 0) == 0 || l.rfind("compilation terminated", 0) == 0 ||
            l.rfind("collect2:", 0) == 0 || l.find("note: (if you use") != std::string::npos) {
            keeping = false;
            continue;
        }
        if (l.find(": In function") != std::string::npos || l.find(": In member function") != std::string::npos ||
            l.find(": At global scope") != std::string::npos || l.find(": In instantiation of") != std::string::npos ||
            l.find(": In lambda function") != std::string::npos) {
            context = l;
            keeping = false;
            continue;
        }
        const bool is_error = l.find("error:") != std::string::npos || l.find("undefined reference") != std::string::npos;
        const bool is_note = l.find(": note:") != std::string::npos || l.find("required from") != std::string::npos;
        if (is_error) {
            if (errors >= max_errors) {
                keeping = false;
                continue;
            }
            if (first && wrapper_error != nullptr) *wrapper_error = l.rfind(wrapper_file_name, 0) == 0;
            first = false;
            ++errors;
            notes = 0;
            if (!context.empty()) {
                emit(context);
                context.clear();
            }
            emit(l);
            keeping = true;
        } else if (is_note && errors > 0 && errors <= max_errors && notes < 2 && keeping) {
            ++notes;
            emit(l);
        } else {
            keeping = false;
        }
    }
    if (errors == 0) {
        // Not a diagnostic we recognise (a crashed compiler, a missing linker): the tail.
        for (std::size_t i = lines.size() > 12 ? lines.size() - 12 : 0; i < lines.size(); ++i) emit(lines[i]);
    }
    while (!out.empty() && out.back() == '\n') out.pop_back();
    return out;
}

/// Compiles model sources into cached modules. Cheap to construct; one per loop is enough.
/// `compile` may be called from several threads at once (and several processes share a cache).
class jit_compiler {
public:
    explicit jit_compiler(jit_options opt = {}) : opt_(std::move(opt)), root_(module_cache_dir(opt_.cache_dir)) {
        const std::filesystem::path hdr = opt_.api_header.empty()
                                              ? std::filesystem::path(__FILE__).parent_path().parent_path() / "feature_api.hpp"
                                              : std::filesystem::path(opt_.api_header);
        header_text_ = read_file(hdr);
        std::error_code ec;
        std::filesystem::create_directories(root_ / "modules", ec);
        if (ec) throw io_error("elemental.io.cache_dir", "cannot create the module cache " + root_.string() + ": " + ec.message());
        remove_stale_scratch(root_);
    }

    [[nodiscard]] const jit_options& options() const noexcept { return opt_; }
    [[nodiscard]] const std::filesystem::path& cache_dir() const noexcept { return root_; }

    /// The flags every module is built with (the PCH gets the same, minus -shared and the link flags).
    [[nodiscard]] std::vector<std::string> module_flags() const {
        std::vector<std::string> f = {"-std=c++20", "-O2", "-fPIC"};
        if (opt_.march_native) f.emplace_back("-march=native");
        // Hidden symbols except the entry point; no STB_GNU_UNIQUE so dlclose really unloads;
        // plain-text diagnostics; -Wreturn-type as an error (a missing return is garbage).
        for (const char* x : {"-fvisibility=hidden", "-fno-gnu-unique", "-fdiagnostics-color=never",
                              "-fdiagnostics-urls=never", "-fmax-errors=5", "-Werror=return-type", "-pipe"})
            f.emplace_back(x);
        return f;
    }

    /// Compiler version and resolved target CPU (part of every cache key). Asking the compiler
    /// costs two runs of it (~50 ms), so the answer is remembered per process and on disk under
    /// `<cache>/compilers/`, keyed by the compiler binary (resolved path, size, mtime, inode)
    /// and, with -march=native, the host and CPU model: a fresh process's cache hit stays a
    /// file lookup and a dlopen.
    [[nodiscard]] const std::string& compiler_identity() const {
        static std::mutex m;
        static std::map<std::string, std::string> known;
        const std::string k = opt_.compiler + (opt_.march_native ? "|native" : "");
        std::lock_guard lock(m);
        if (auto it = known.find(k); it != known.end()) return it->second;
        const std::string stamp = binary_stamp();
        const auto remembered = root_ / "compilers" / (sha256_hex(stamp).substr(0, 32) + ".txt");
        std::error_code ec;
        if (!stamp.empty() && std::filesystem::exists(remembered, ec)) {
            std::string id = read_file(remembered);
            if (!id.empty()) return known.emplace(k, id).first->second;
        }
        process_result v;
        try {
            v = run_process({opt_.compiler, "--version"}, {}, 30);
        } catch (const io_error& e) {
            throw compile_error("elemental.compile.no_compiler",
                                "cannot run the compiler \"" + opt_.compiler + "\" (" + e.what() +
                                    "); install g++ or set jit.compiler");
        }
        if (!v.ok())
            throw compile_error("elemental.compile.no_compiler",
                                "\"" + opt_.compiler + " --version\" failed; install g++ or set jit.compiler");
        std::string id = v.output.substr(0, v.output.find('\n'));
        if (opt_.march_native) {
            const auto t = run_process({opt_.compiler, "-march=native", "-Q", "--help=target"}, {}, 30);
            const auto p = t.output.find("-march=");
            if (p != std::string::npos) {
                auto line = t.output.substr(p, t.output.find('\n', p) - p);
                std::string squeezed;
                for (char c : line)
                    if (c != ' ' && c != '\t') squeezed.push_back(c);
                id += " " + squeezed;
            }
        }
        if (!stamp.empty()) write_file_atomic(remembered, id);
        return known.emplace(k, id).first->second;
    }

    /// The text of the API header modules are built against (read once, at construction).
    [[nodiscard]] const std::string& api_header_text() const noexcept { return header_text_; }

    /// The content address of a module: SHA-256 of ABI version, compiler identity, flags, API
    /// header and the generated translation unit.
    [[nodiscard]] std::string module_key(std::string_view translation_unit) const {
        sha256 h;
        h.field("elemental-module").field(std::to_string(ELEMENTAL_MODULE_ABI_VERSION)).field(compiler_identity());
        for (const auto& f : module_flags()) h.field(f);
        h.field("-shared").field("-Wl,-z,defs").field(api_header_text()).field(translation_unit);
        return h.hex();
    }

    /// Compiles `source` (the model's code, as extracted and checked) for `c`, or returns the
    /// cached module. Model faults come back as diagnostics; a missing compiler or an unwritable
    /// cache throw (re-prompting cannot fix those).
    compile_result compile(const contract& c, std::string_view source, int obs_dim, int act_dim = 0) const {
        const auto t0 = std::chrono::steady_clock::now();
        compile_result r;
        const std::string tu = generate_translation_unit(c, source, obs_dim, act_dim);
        r.key = module_key(tu);
        const auto so = root_ / "modules" / (r.key + ".so");
        auto done = [&] {
            r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            return r;
        };
        std::error_code ec;
        if (std::filesystem::exists(so, ec)) {
            r.module_path = so;
            r.cache_hit = true;
            return done();
        }
        const auto inc = include_dir();
        scratch_dir tmp(root_, r.key.substr(0, 16));
        write_file_atomic(tmp.path() / "elemental_module.cpp", tu);
        std::vector<std::string> argv = {opt_.compiler};
        for (const auto& f : module_flags()) argv.push_back(f);
        for (const char* x : {"-shared", "-Wl,-z,defs"}) argv.emplace_back(x);
        argv.push_back("-I" + inc.string());
        for (const char* x : {"-o", "module.so", "elemental_module.cpp"}) argv.emplace_back(x);
        // TMPDIR inside the scratch directory: the driver's intermediate object and any file of
        // a killed compiler go away with it, never into /tmp.
        const auto p = run_process(argv, tmp.path().string(), opt_.compile_timeout_seconds, 1 << 20,
                                   {"TMPDIR=" + tmp.path().string()});
        if (p.timed_out) {
            r.diag = make_diagnostic("elemental.compile.timeout",
                                     "the compiler did not finish within " + fmt(opt_.compile_timeout_seconds) +
                                         " s; avoid heavy templates, recursion in constexpr code and huge tables.");
            return done();
        }
        if (p.exit_code != 0 || !std::filesystem::exists(tmp.path() / "module.so", ec)) {
            bool in_wrapper = false;
            const std::string msg =
                trim_compiler_output(p.output, {inc.string() + "/", tmp.path().string() + "/"}, 3, &in_wrapper);
            if (in_wrapper)
                r.diag = make_diagnostic("elemental.compile.signature",
                                         "the code must define, at namespace scope, exactly " + std::string(c.signature) +
                                             " (not a template, not inside a class or namespace). The compiler said:\n" + msg);
            else
                r.diag = make_diagnostic("elemental.compile.error", "the code does not compile:\n" + msg);
            return done();
        }
        write_file_atomic(root_ / "modules" / (r.key + ".cpp"), tu);
        install_file(tmp.path() / "module.so", so);
        r.module_path = so;
        return done();
    }

    /// Removes a cached module (e.g. one that fails to load: a damaged file is rebuilt).
    void forget(const std::string& key) const {
        std::error_code ec;
        std::filesystem::remove(root_ / "modules" / (key + ".so"), ec);
    }

private:
    /// What identifies the compiler binary on this machine: its resolved path, size, mtime and
    /// inode, plus the host name and CPU model when -march=native is on. Empty if not found.
    [[nodiscard]] std::string binary_stamp() const {
        std::filesystem::path exe = opt_.compiler;
        if (opt_.compiler.find('/') == std::string::npos) {
            exe.clear();
            const char* path = std::getenv("PATH");
            std::string_view rest = path != nullptr ? path : "/usr/bin:/bin";
            while (!rest.empty() && exe.empty()) {
                const auto colon = rest.find(':');
                const std::string dir(rest.substr(0, colon));
                rest = colon == std::string_view::npos ? std::string_view() : rest.substr(colon + 1);
                const auto cand = std::filesystem::path(dir.empty() ? "." : dir) / opt_.compiler;
                if (::access(cand.c_str(), X_OK) == 0) exe = cand;
            }
        }
        std::error_code ec;
        const auto real = std::filesystem::canonical(exe, ec);
        struct stat st {};
        if (exe.empty() || ec || ::stat(real.c_str(), &st) != 0) return {};
        std::string s = real.string() + "|" + std::to_string(st.st_size) + "|" + std::to_string(st.st_mtime) + "|" +
                        std::to_string(st.st_ino) + "|" + std::to_string(st.st_dev);
        if (opt_.march_native) {
            char host[256] = {};
            ::gethostname(host, sizeof host - 1);
            s += std::string("|") + host;
            try {
                const std::string info = read_file("/proc/cpuinfo");
                const auto p = info.find("model name");
                if (p != std::string::npos) s += "|" + info.substr(p, info.find('\n', p) - p);
                const auto f = info.find("\nflags");
                if (f != std::string::npos) s += "|" + sha256_hex(info.substr(f, info.find('\n', f + 1) - f));
            } catch (const io_error&) {
                s += "|no-cpuinfo";
            }
        }
        return s;
    }

    static std::string fmt(double x) {
        char b[32];
        std::snprintf(b, sizeof b, "%g", x);
        return b;
    }

    /// The private include directory holding only the API header (and its PCH).
    std::filesystem::path include_dir() const {
        sha256 h;
        h.field(compiler_identity());
        for (const auto& f : module_flags()) h.field(f);
        h.field(api_header_text());
        const auto dir = root_ / "include" / h.hex().substr(0, 24);
        const auto hdr = dir / "elemental" / "feature_api.hpp";
        std::error_code ec;
        if (!std::filesystem::exists(hdr, ec)) write_file_atomic(hdr, api_header_text());
        const auto gch = dir / "elemental" / "feature_api.hpp.gch";
        if (opt_.precompiled_header && !std::filesystem::exists(gch, ec) && !pch_failed_) {
            scratch_dir tmp(root_, "pch");
            std::vector<std::string> argv = {opt_.compiler};
            for (const auto& f : module_flags()) argv.push_back(f);
            for (const char* x : {"-x", "c++-header"}) argv.emplace_back(x);
            argv.push_back(hdr.string());
            argv.emplace_back("-o");
            argv.push_back((tmp.path() / "feature_api.hpp.gch").string());
            const auto p = run_process(argv, tmp.path().string(), opt_.compile_timeout_seconds, 1 << 20,
                                       {"TMPDIR=" + tmp.path().string()});
            if (p.ok() && std::filesystem::exists(tmp.path() / "feature_api.hpp.gch", ec))
                install_file(tmp.path() / "feature_api.hpp.gch", gch);
            else
                pch_failed_ = true; // modules still build, from the plain header
        }
        return dir;
    }

    jit_options opt_;
    std::filesystem::path root_;
    std::string header_text_;
    mutable std::atomic<bool> pch_failed_{false};
};

} // namespace elemental
