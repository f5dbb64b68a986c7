#pragma once
/// \file
/// Running an external program (the compiler) with a wall-clock timeout: `posix_spawn` (cheap
/// even from a large host process, unlike fork), its own process group so a timeout kills the
/// driver *and* the cc1plus/ld it started, stdout and stderr captured together, the child
/// always reaped. The locale is forced to C so the compiler's messages are plain ASCII English.
#include <elemental/util/error.hpp>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>
#include <vector>

extern char** environ;

namespace elemental {

/// How a child program ended.
struct process_result {
    int exit_code = -1;    ///< exit status when it exited normally, else -1
    int signal = 0;        ///< the signal that ended it, else 0
    bool timed_out = false;
    std::string output;    ///< stdout and stderr, interleaved, capped at `max_output`
    double seconds = 0;
    [[nodiscard]] bool ok() const noexcept { return exit_code == 0 && !timed_out; }
};

namespace detail {

/// Closes a file descriptor on scope exit.
struct fd_guard {
    int fd = -1;
    fd_guard() = default;
    explicit fd_guard(int f) : fd(f) {}
    fd_guard(const fd_guard&) = delete;
    fd_guard& operator=(const fd_guard&) = delete;
    ~fd_guard() { reset(); }
    void reset(int f = -1) {
        if (fd >= 0) ::close(fd);
        fd = f;
    }
    int release() {
        const int f = fd;
        fd = -1;
        return f;
    }
};

/// Milliseconds left until `deadline` (>= 0).
inline int ms_left(std::chrono::steady_clock::time_point deadline) {
    const auto d = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    return d.count() < 0 ? 0 : static_cast<int>(std::min<long long>(d.count(), 1 << 30));
}

} // namespace detail

/// Runs `argv` (argv[0] looked up in PATH) in `cwd`, killing its whole process group after
/// `timeout_seconds`. Throws io_error only when the program cannot be started at all.
/// `env` entries ("NAME=value") are added to (or replace) the inherited environment.
inline process_result run_process(const std::vector<std::string>& argv, const std::string& cwd, double timeout_seconds,
                                  std::size_t max_output = 1 << 20, const std::vector<std::string>& env = {}) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    process_result r;
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
        throw io_error("elemental.io.pipe", std::string("cannot create a pipe: ") + std::strerror(errno));
    detail::fd_guard rd(fds[0]), wr(fds[1]);

    posix_spawn_file_actions_t fa;
    posix_spawnattr_t attr;
    posix_spawn_file_actions_init(&fa);
    posix_spawnattr_init(&attr);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, wr.fd, 1);
    posix_spawn_file_actions_adddup2(&fa, wr.fd, 2);
    if (!cwd.empty()) posix_spawn_file_actions_addchdir_np(&fa, cwd.c_str());
    posix_spawnattr_setpgroup(&attr, 0);
    sigset_t none, all;
    sigemptyset(&none);
    sigfillset(&all);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &all);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);

    std::vector<std::string> env_store;
    for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
        const std::string_view v(*e);
        if (v.rfind("LC_", 0) == 0 || v.rfind("LANG=", 0) == 0 || v.rfind("LANGUAGE=", 0) == 0 ||
            v.rfind("GCC_COLORS=", 0) == 0 || v.rfind("GCC_URLS=", 0) == 0)
            continue;
        bool replaced = false;
        for (const auto& e2 : env) replaced = replaced || v.substr(0, v.find('=') + 1) == e2.substr(0, e2.find('=') + 1);
        if (replaced) continue;
        env_store.emplace_back(v);
    }
    env_store.emplace_back("LC_ALL=C");
    for (const auto& e : env) env_store.push_back(e);
    std::vector<char*> envp, args;
    for (auto& s : env_store) envp.push_back(s.data());
    envp.push_back(nullptr);
    std::vector<std::string> argv_store = argv;
    for (auto& s : argv_store) args.push_back(s.data());
    args.push_back(nullptr);

    pid_t pid = -1;
    const int rc = ::posix_spawnp(&pid, args[0], &fa, &attr, args.data(), envp.data());
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (rc != 0)
        throw io_error("elemental.io.spawn", "cannot run " + argv[0] + ": " + std::strerror(rc));
    wr.reset();

    const auto deadline = t0 + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(timeout_seconds));
    char buf[8192];
    for (;;) {
        pollfd p{rd.fd, POLLIN, 0};
        const int left = detail::ms_left(deadline);
        const int pr = ::poll(&p, 1, left);
        if (pr < 0 && errno == EINTR) continue;
        if (pr == 0 || left == 0) {
            r.timed_out = true;
            ::kill(-pid, SIGKILL);
            break;
        }
        const ssize_t n = ::read(rd.fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break; // EOF: every holder of the write end (the group) has exited or closed it
        if (r.output.size() < max_output) r.output.append(buf, static_cast<std::size_t>(std::min<std::size_t>(n, max_output - r.output.size())));
    }
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    // After a timeout, make sure nothing the driver started outlives it (cc1plus, ld).
    if (r.timed_out) ::kill(-pid, SIGKILL);
    if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
    r.seconds = std::chrono::duration<double>(clock::now() - t0).count();
    return r;
}

} // namespace elemental
