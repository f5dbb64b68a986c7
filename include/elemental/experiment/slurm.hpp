#pragma once
/// \file
/// A job manifest (experiment/jobs.hpp) as Slurm job arrays: one sbatch script per stage of
/// the manifest (array index = manifest index; only the jobs not yet finished; resources the
/// most any of them asks; one log per task, appended to on a requeue), each stage after the one
/// before it (`--dependency=afterok`), and a merge job after the last stage that builds the
/// tables (`elemental job FILE --merge`). `submit.sh` submits them by hand; `submit_slurm` does
/// the same through `sbatch --parsable`.
///
/// Requeue: every array task is `--requeue` and its job resumes from its run directory, so a
/// preempted task that Slurm starts again continues where it stopped, and one that failed or was
/// cancelled is submitted again by planning again (only unfinished jobs are in the arrays).
#include <elemental/experiment/jobs.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/error.hpp>

#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

extern char** environ;

namespace elemental {

/// What a cluster adds to every script: extra `#SBATCH` options ("--partition=cpu",
/// "--account=lab"), and the program the jobs run (the running `elemental`).
struct slurm_options {
    std::vector<std::string> sbatch;
    std::filesystem::path exe;
};

/// One stage's script and the manifest indices of its array.
struct slurm_stage {
    int stage = 0;
    std::filesystem::path script;
    std::vector<std::size_t> indices;
};

/// The scripts written for a manifest.
struct slurm_scripts {
    std::filesystem::path dir, logs, merge, submit;
    std::vector<slurm_stage> stages; ///< stages with unfinished jobs, in order
};

namespace slurm_detail {

inline std::string quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

} // namespace slurm_detail

/// "0-3,5,7-9": the indices as sbatch's --array takes them.
inline std::string slurm_array_spec(const std::vector<std::size_t>& indices) {
    std::string s;
    for (std::size_t i = 0; i < indices.size();) {
        std::size_t k = i;
        while (k + 1 < indices.size() && indices[k + 1] == indices[k] + 1) ++k;
        if (!s.empty()) s += ",";
        s += std::to_string(indices[i]);
        if (k > i) s += "-" + std::to_string(indices[k]);
        i = k + 1;
    }
    return s;
}

/// Where the scripts of the manifest `file` go: FILE's directory / <stem>.slurm.
inline std::filesystem::path slurm_dir(const std::filesystem::path& file) {
    return std::filesystem::absolute(file).parent_path() / (file.stem().string() + ".slurm");
}

/// Writes the stage scripts, the merge script and submit.sh for the unfinished jobs of `m`.
inline slurm_scripts write_slurm_scripts(const job_manifest& m, const std::filesystem::path& file, const slurm_options& o) {
    using slurm_detail::quote;
    slurm_scripts out;
    out.dir = slurm_dir(file);
    out.logs = out.dir / "logs";
    std::filesystem::create_directories(out.logs);
    const std::string manifest = std::filesystem::absolute(file).lexically_normal().string();
    const std::string exe = o.exe.string();
    const std::string name = "elemental-" + m.hash().substr(0, 8);
    std::string extra;
    for (const auto& s : o.sbatch) extra += "#SBATCH " + s + "\n";
    auto mode_x = [](const std::filesystem::path& p) { ::chmod(p.c_str(), 0755); };
    for (int st = 0; st < m.stages(); ++st) {
        slurm_stage sg;
        sg.stage = st;
        job_resources r{1, 256, 1};
        for (const auto& j : m.jobs)
            if (j.stage == st && !job_finished(m, j)) {
                sg.indices.push_back(j.index);
                r.cpus = std::max(r.cpus, j.resources.cpus);
                r.mem_mb = std::max(r.mem_mb, j.resources.mem_mb);
                r.minutes = std::max(r.minutes, j.resources.minutes);
            }
        if (sg.indices.empty()) continue;
        sg.script = out.dir / ("stage" + std::to_string(st) + ".sbatch");
        std::ostringstream s;
        s << "#!/bin/bash\n"
          << "# Stage " << st << " of the job manifest " << manifest << " (hash " << m.hash().substr(0, 16) << "): "
          << sg.indices.size() << " jobs. Array index = manifest index; written by `elemental table --plan-jobs --slurm`.\n"
          << "#SBATCH --job-name=" << name << "-s" << st << "\n"
          << "#SBATCH --array=" << slurm_array_spec(sg.indices) << "\n"
          << "#SBATCH --ntasks=1\n"
          << "#SBATCH --cpus-per-task=" << r.cpus << "\n"
          << "#SBATCH --mem=" << r.mem_mb << "M\n"
          << "#SBATCH --time=" << r.minutes << "\n"
          << "#SBATCH --output=" << (out.logs / "%A_%a.log").string() << "\n"
          << "#SBATCH --open-mode=append\n"
          << "#SBATCH --requeue\n"
          << extra << "set -eu\n"
          << "echo \"[slurm] job ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID:-?} on $(hostname), restart ${SLURM_RESTART_COUNT:-0}\"\n"
          << "exec " << quote(exe) << " job " << quote(manifest) << " --index \"$SLURM_ARRAY_TASK_ID\"\n";
        write_file_atomic(sg.script, s.str());
        mode_x(sg.script);
        out.stages.push_back(std::move(sg));
    }
    out.merge = out.dir / "merge.sbatch";
    {
        std::ostringstream s;
        s << "#!/bin/bash\n"
          << "# Builds the tables of " << manifest << " once every job has finished.\n"
          << "#SBATCH --job-name=" << name << "-merge\n"
          << "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n#SBATCH --mem=1024M\n#SBATCH --time=10\n"
          << "#SBATCH --output=" << (out.logs / "merge_%j.log").string() << "\n"
          << extra << "set -eu\n"
          << "exec " << quote(exe) << " job " << quote(manifest) << " --merge\n";
        write_file_atomic(out.merge, s.str());
        mode_x(out.merge);
    }
    out.submit = out.dir / "submit.sh";
    {
        std::ostringstream s;
        s << "#!/bin/bash\n# Submits the stages (each after the one before it) and the merge job.\nset -euo pipefail\n"
          << "cd " << quote(out.dir.string()) << "\nprev=\"\"\n"
          << "dep() { if [ -n \"$prev\" ]; then echo \"--dependency=afterok:$prev\"; fi; }\n";
        for (const auto& sg : out.stages)
            s << "prev=$(sbatch --parsable $(dep) --kill-on-invalid-dep=yes " << sg.script.filename().string() << " | cut -d';' -f1)\n"
              << "echo \"stage " << sg.stage << ": job $prev\"\n";
        s << "m=$(sbatch --parsable $(dep) --kill-on-invalid-dep=yes merge.sbatch | cut -d';' -f1)\necho \"merge: job $m\"\n";
        write_file_atomic(out.submit, s.str());
        mode_x(out.submit);
    }
    return out;
}

/// The path of `name` on PATH, or "" when it is not there.
inline std::filesystem::path find_on_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    std::stringstream in(path ? path : "");
    std::string d;
    while (std::getline(in, d, ':')) {
        if (d.empty()) continue;
        const std::filesystem::path p = std::filesystem::path(d) / name;
        if (::access(p.c_str(), X_OK) == 0 && std::filesystem::is_regular_file(p)) return p;
    }
    return {};
}

/// The job ids `submit_slurm` got from sbatch.
struct slurm_submission {
    std::vector<std::string> stage_jobs;
    std::string merge_job;
};

namespace slurm_detail {

/// Runs `sbatch --parsable ARGS...` and returns the job id it prints.
inline std::string sbatch(const std::filesystem::path& exe, const std::vector<std::string>& args) {
    int fds[2];
    if (::pipe(fds) != 0) throw io_error("elemental.slurm.sbatch", std::string("pipe: ") + std::strerror(errno));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    std::vector<std::string> all = {exe.string(), "--parsable"};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(fds[1]);
    if (rc != 0) {
        ::close(fds[0]);
        throw io_error("elemental.slurm.sbatch", "cannot start " + exe.string() + ": " + std::strerror(rc));
    }
    std::string text;
    char buf[512];
    for (;;) {
        const ssize_t n = ::read(fds[0], buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        text.append(buf, static_cast<std::size_t>(n));
    }
    ::close(fds[0]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    std::string cmd;
    for (const auto& a : all) cmd += (cmd.empty() ? "" : " ") + a;
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        throw io_error("elemental.slurm.sbatch", "`" + cmd + "` failed (exit " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                                                     "; its message is above)");
    const std::string id = text.substr(0, text.find_first_of(";\n"));
    if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
        throw io_error("elemental.slurm.sbatch", "`" + cmd + "` printed \"" + text + "\", not a job id");
    return id;
}

} // namespace slurm_detail

/// Submits the scripts with `sbatch` (found on PATH): each stage after the one before it, the
/// merge job after the last (`afterok`; `--kill-on-invalid-dep=yes`, so a failed stage cancels
/// what waits on it instead of leaving it pending for ever).
inline slurm_submission submit_slurm(const slurm_scripts& s, std::ostream& log) {
    const std::filesystem::path sbatch = find_on_path("sbatch");
    if (sbatch.empty()) {
        const char* path = std::getenv("PATH");
        throw io_error("elemental.slurm.no_sbatch", std::string("--submit: sbatch is not on PATH (") + (path ? path : "") +
                                                        "); install Slurm's client, submit " + s.submit.string() +
                                                        " on the cluster, or run the manifest here with elemental job FILE -j N");
    }
    slurm_submission out;
    std::string prev;
    for (const auto& st : s.stages) {
        std::vector<std::string> args;
        if (!prev.empty()) args.push_back("--dependency=afterok:" + prev);
        args.push_back("--kill-on-invalid-dep=yes");
        args.push_back(st.script.string());
        prev = slurm_detail::sbatch(sbatch, args);
        out.stage_jobs.push_back(prev);
        log << "slurm: stage " << st.stage << " (" << st.indices.size() << " jobs, array " << slurm_array_spec(st.indices) << "): job " << prev << "\n";
    }
    std::vector<std::string> args;
    if (!prev.empty()) args.push_back("--dependency=afterok:" + prev);
    args.push_back("--kill-on-invalid-dep=yes");
    args.push_back(s.merge.string());
    out.merge_job = slurm_detail::sbatch(sbatch, args);
    log << "slurm: merge job " << out.merge_job << " (after " << (prev.empty() ? "nothing: every job had finished" : "job " + prev) << ")\n";
    return out;
}

} // namespace elemental
