#pragma once
/// \file
/// Running untrusted code in a forked child: resource limits, an optional seccomp filter, a pipe
/// back to the parent, a wall-clock timeout after which the child is killed, and a wait that
/// always reaps it. The probe (probe.hpp) runs a freshly compiled module here before the host
/// ever calls it; the module's long-lived worker (worker.hpp) starts with the same child set-up
/// (`enter_child`) and seals itself with the same filter, writing only to its socket.
///
/// Limits in the child: RLIMIT_CPU (seconds of CPU; SIGXCPU, then SIGKILL one second later),
/// RLIMIT_AS (the parent's current address space plus a budget, since the child starts as a
/// copy of the parent), RLIMIT_FSIZE = 0 (any file write raises SIGXFSZ), RLIMIT_NPROC = 0
/// (no new processes; not enforced for root, which the seccomp filter covers), RLIMIT_CORE = 0
/// (a crash leaves no core file). Where the kernel allows it, a seccomp filter then admits only
/// the system calls that computing needs (memory, futex, exit, signals to itself, and writes to
/// the result pipe); any other call kills the child with SIGSYS. Where it does not (no
/// PR_SET_SECCOMP, or another architecture), the child runs with the rlimits only and the
/// result says so in `notes`.
///
/// Forking a multi-threaded host is safe here because the child only calls functions glibc
/// makes fork-safe (malloc, dlopen: their locks are reset in the child) and leaves with `_exit`.
#include <elemental/features/process.hpp>
#include <elemental/util/error.hpp>

#include <linux/audit.h>
#include <linux/filter.h>
#include <linux/seccomp.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

namespace elemental {

/// Where the host evaluates model-written modules after the probe (config `jit.isolation`).
enum class module_isolation {
    process,   ///< in a sandboxed worker process (worker.hpp): a crash fails only its candidate; the default
    in_process ///< dlopen'ed into the host: no round trip, but a crash on an unseen state ends the run
};

/// Resource limits of a sandboxed child.
struct sandbox_limits {
    double cpu_seconds = 5.0;   ///< RLIMIT_CPU, rounded up to whole seconds
    double wall_seconds = 10.0; ///< the parent kills the child after this
    std::size_t memory_mb = 1024; ///< extra address space on top of the parent's current size
    bool seccomp = true;        ///< install the seccomp filter where the kernel allows it
};

/// How a sandboxed child ended, and what it sent.
struct sandbox_result {
    std::string data;      ///< bytes the child wrote to its pipe
    int exit_code = -1;    ///< when it exited normally
    int signal = 0;        ///< the signal that ended it
    bool timed_out = false; ///< killed by the parent at the wall-clock limit
    double seconds = 0;
    std::string notes;     ///< e.g. why seccomp was not applied
};

/// The short name of a signal ("SIGSEGV"), or "signal N".
inline std::string signal_name(int sig) {
    if (const char* a = ::sigabbrev_np(sig); a != nullptr) return std::string("SIG") + a;
    return "signal " + std::to_string(sig);
}

namespace detail {

#if defined(__x86_64__)
inline constexpr unsigned sandbox_audit_arch = AUDIT_ARCH_X86_64;
#define ELEMENTAL_HAVE_SECCOMP 1
#elif defined(__aarch64__)
inline constexpr unsigned sandbox_audit_arch = AUDIT_ARCH_AARCH64;
#define ELEMENTAL_HAVE_SECCOMP 1
#else
#define ELEMENTAL_HAVE_SECCOMP 0
#endif

/// Installs the allow-list filter; writes are allowed only to `out_fd`. Returns an empty string
/// or the reason it could not be installed.
inline std::string install_seccomp(int out_fd) {
#if ELEMENTAL_HAVE_SECCOMP
    if (::prctl(PR_GET_SECCOMP, 0, 0, 0, 0) < 0) return "seccomp not available in this kernel; rlimits only";
    std::vector<sock_filter> f;
    auto stmt = [&](unsigned short code, unsigned k) { f.push_back(BPF_STMT(code, k)); };
    auto jump = [&](unsigned short code, unsigned k, unsigned char jt, unsigned char jf) {
        f.push_back(BPF_JUMP(code, k, jt, jf));
    };
    // Wrong architecture (e.g. the 32-bit ABI) -> kill.
    stmt(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, arch));
    jump(BPF_JMP | BPF_JEQ | BPF_K, sandbox_audit_arch, 1, 0);
    stmt(BPF_RET | BPF_K, SECCOMP_RET_KILL_PROCESS);
    stmt(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, nr));
#if defined(__x86_64__)
    // x32 system calls share the architecture value; refuse them.
    jump(BPF_JMP | BPF_JGE | BPF_K, 0x40000000u, 0, 1);
    stmt(BPF_RET | BPF_K, SECCOMP_RET_KILL_PROCESS);
#endif
    // write(out_fd, ...) only.
    jump(BPF_JMP | BPF_JEQ | BPF_K, SYS_write, 0, 3);
    stmt(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, args[0]));
    jump(BPF_JMP | BPF_JEQ | BPF_K, static_cast<unsigned>(out_fd), 9, 8); // -> allow / kill below
    stmt(BPF_LD | BPF_W | BPF_ABS, offsetof(seccomp_data, nr));
    const unsigned allowed[] = {
        SYS_read, SYS_exit, SYS_exit_group, SYS_rt_sigreturn, SYS_rt_sigprocmask, SYS_brk, SYS_mmap, SYS_munmap,
        SYS_mremap, SYS_mprotect, SYS_madvise, SYS_futex, SYS_getpid, SYS_gettid, SYS_tgkill, SYS_clock_gettime,
        SYS_close, SYS_rt_sigaction,
    };
    // The block: [allowed checks...][kill][allow]; the write branch above jumps into it.
    const std::size_t write_fix = f.size() - 2; // the args[0] comparison
    for (std::size_t i = 0; i < std::size(allowed); ++i) {
        const std::size_t remaining = std::size(allowed) - i - 1;
        jump(BPF_JMP | BPF_JEQ | BPF_K, allowed[i], static_cast<unsigned char>(remaining + 1), 0);
    }
    stmt(BPF_RET | BPF_K, SECCOMP_RET_KILL_PROCESS);
    stmt(BPF_RET | BPF_K, SECCOMP_RET_ALLOW);
    // Patch the write branch: true -> allow (last), false -> kill (second to last).
    const std::size_t allow_at = f.size() - 1, kill_at = f.size() - 2;
    f[write_fix].jt = static_cast<unsigned char>(allow_at - write_fix - 1);
    f[write_fix].jf = static_cast<unsigned char>(kill_at - write_fix - 1);
    sock_fprog prog{static_cast<unsigned short>(f.size()), f.data()};
    if (::prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0) return std::string("no_new_privs refused: ") + std::strerror(errno);
    if (::prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, &prog, 0, 0) != 0)
        return std::string("seccomp filter refused (") + std::strerror(errno) + "); rlimits only";
    return {};
#else
    (void)out_fd;
    return "seccomp filter not built for this architecture; rlimits only";
#endif
}

/// Bytes of address space the process maps now (from /proc/self/statm), 0 if unknown.
inline std::size_t current_address_space() {
    std::FILE* f = std::fopen("/proc/self/statm", "r");
    if (f == nullptr) return 0;
    unsigned long pages = 0;
    const int n = std::fscanf(f, "%lu", &pages);
    std::fclose(f);
    return n == 1 ? static_cast<std::size_t>(pages) * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE)) : 0;
}

inline bool write_all(int fd, const void* data, std::size_t n) {
    const char* p = static_cast<const char*>(data);
    while (n > 0) {
        const ssize_t w = ::write(fd, p, n);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) return false;
        p += w;
        n -= static_cast<std::size_t>(w);
    }
    return true;
}

/// The first steps of every sandboxed child (fork-safe calls only): its own process group,
/// default signal actions, nothing blocked, stdin/stdout/stderr on /dev/null (no I/O allowed),
/// then the limits: CPU seconds (when `cpu_limit`: a long-lived worker accumulates CPU over a
/// whole run and is bounded per batch by wall-clock time instead), address space as the parent's
/// `as_now` plus the budget, no file writes, no core file, no new processes.
inline void enter_child(const sandbox_limits& limits, std::size_t as_now, bool cpu_limit) {
    ::setpgid(0, 0);
    for (int s = 1; s < NSIG; ++s)
        if (s != SIGKILL && s != SIGSTOP) ::signal(s, SIG_DFL);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    const int devnull = ::open("/dev/null", O_RDWR);
    if (devnull >= 0) {
        ::dup2(devnull, 0);
        ::dup2(devnull, 1);
        ::dup2(devnull, 2);
        if (devnull > 2) ::close(devnull);
    }
    rlimit lim{};
    if (cpu_limit) {
        const auto cpu = static_cast<rlim_t>(std::max(1.0, std::ceil(limits.cpu_seconds)));
        lim = {cpu, cpu + 1};
        ::setrlimit(RLIMIT_CPU, &lim);
    }
    if (limits.memory_mb > 0) {
        const rlim_t as = static_cast<rlim_t>(as_now + limits.memory_mb * (std::size_t{1} << 20));
        lim = {as, as};
        ::setrlimit(RLIMIT_AS, &lim);
    }
    lim = {0, 0};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    ::setrlimit(RLIMIT_CORE, &lim);
    ::setrlimit(RLIMIT_NPROC, &lim);
}

} // namespace detail

/// What the child body gets: the pipe to write results to, and a call that seals the sandbox
/// (installs the seccomp filter) once the body has done what needs the file system (dlopen).
struct sandbox_child {
    int out_fd = -1;
    bool want_seccomp = true;
    std::string seal_note; ///< set by seal(): empty when the filter is on
    bool sealed = false;
    /// Installs the seccomp filter (if wanted); returns false and sets seal_note when it cannot.
    bool seal() {
        sealed = true;
        if (!want_seccomp) {
            seal_note = "seccomp disabled by configuration; rlimits only";
            return false;
        }
        seal_note = detail::install_seccomp(out_fd);
        return seal_note.empty();
    }
    [[nodiscard]] bool write(const void* data, std::size_t n) const { return detail::write_all(out_fd, data, n); }
};

/// Runs `body` in a forked child under `limits`; returns what it wrote and how it ended. The
/// child exits with the body's return value (0..255) through `_exit`, never returning into the
/// caller's stack; exceptions in the body end it with status 125.
inline sandbox_result run_sandboxed(const std::function<int(sandbox_child&)>& body, const sandbox_limits& limits) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    sandbox_result r;
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
        throw io_error("elemental.io.pipe", std::string("cannot create a pipe: ") + std::strerror(errno));
    detail::fd_guard rd(fds[0]), wr(fds[1]);
    const std::size_t as_now = detail::current_address_space();
    std::fflush(nullptr); // nothing buffered in the parent's stdio is written twice
    const pid_t pid = ::fork();
    if (pid < 0) throw io_error("elemental.io.fork", std::string("cannot fork the probe: ") + std::strerror(errno));
    if (pid == 0) {
        // ---- child: only fork-safe work, leave with _exit.
        ::close(fds[0]);
        detail::enter_child(limits, as_now, true);
        int code = 0;
        try {
            sandbox_child c;
            c.out_fd = fds[1];
            c.want_seccomp = limits.seccomp;
            code = body(c);
        } catch (...) {
            code = 125;
        }
        ::_exit(code & 255);
    }
    // ---- parent
    wr.reset();
    const auto deadline = t0 + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(limits.wall_seconds));
    char buf[65536];
    for (;;) {
        pollfd p{rd.fd, POLLIN, 0};
        const int left = detail::ms_left(deadline);
        const int pr = left == 0 ? 0 : ::poll(&p, 1, left);
        if (pr < 0 && errno == EINTR) continue;
        if (pr == 0) {
            r.timed_out = true;
            ::kill(pid, SIGKILL);
            break;
        }
        const ssize_t n = ::read(rd.fd, buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        if (r.data.size() < (std::size_t{256} << 20)) r.data.append(buf, static_cast<std::size_t>(n));
    }
    // EOF can come before the exit (the child closed the pipe, then hangs): wait with the same
    // deadline, then kill; reap in every case.
    int status = 0;
    for (;;) {
        const pid_t w = ::waitpid(pid, &status, r.timed_out ? 0 : WNOHANG);
        if (w == pid) break;
        if (w < 0 && errno == EINTR) continue;
        if (w < 0) break;
        if (detail::ms_left(deadline) == 0) {
            r.timed_out = true;
            ::kill(pid, SIGKILL);
            continue;
        }
        ::usleep(1000);
    }
    if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
    if (r.timed_out && r.signal == SIGKILL) r.signal = 0; // ours, reported as the timeout
    r.seconds = std::chrono::duration<double>(clock::now() - t0).count();
    return r;
}

} // namespace elemental
