#pragma once
/// \file
/// Evaluating a module where its crash cannot end the host (issue 19): after the probe accepted
/// a module, a forked worker process under the probe's limits (sandbox.hpp: address space, no
/// file writes, no new processes, seccomp; no CPU limit, since it lives for a whole candidate:
/// each batch has a wall-clock limit instead) loads it and evaluates the batches the loop hands
/// to `feature_module::compute`. The host never loads the module itself.
///
/// One batch is one round trip: the host copies the obs_dim x N block into memory shared with
/// the worker (an anonymous MAP_SHARED mapping made before the fork, sized once per module),
/// sends one byte on a socket pair, and reads one byte back (the wait bounded by SO_RCVTIMEO);
/// the worker's outputs are already in the shared block. No allocation and no other system
/// call per batch; blocks larger than the shared capacity go in several round trips.
///
/// When the worker dies (a signal: the socket reads end-of-file) or misses the deadline, a fresh
/// worker replays the same block one observation at a time, publishing the index it is on, so
/// the error names the observation and its numbers. The failure is then sticky: every later call
/// throws the same `probe_error` (tags `elemental.features.crash` / `.hang`), which the loop
/// treats like a module that throws at run time: its candidate fails, the run goes on.
#include <elemental/feature_api.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/fault.hpp>
#include <elemental/features/probe.hpp>
#include <elemental/features/sandbox.hpp>
#include <elemental/features/text.hpp>
#include <elemental/util/error.hpp>

#include <Eigen/Core>

#include <dlfcn.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

namespace elemental {

namespace detail {

/// The error for a status a module's `compute` returned (names changed, exception, other).
[[noreturn]] inline void throw_module_status(std::int32_t s, std::int32_t slot, const char* msg, const std::vector<std::string>& names,
                                             const std::string& at) {
    if (s == ELEMENTAL_STATUS_NAMES_CHANGED)
        throw probe_error("elemental.features.names_changed",
                          "the module's output #" + std::to_string(slot + 1) + " is no longer \"" +
                              (slot >= 0 && slot < static_cast<std::int32_t>(names.size()) ? names[static_cast<std::size_t>(slot)]
                                                                                           : std::string("?")) +
                              "\"" + at);
    if (s == ELEMENTAL_STATUS_EXCEPTION) throw probe_error("elemental.features.exception", "the module threw (" + std::string(msg) + ")" + at);
    throw probe_error("elemental.features.status", "the module returned status " + std::to_string(s) + at);
}

/// The head of the memory shared with a worker; the blocks follow it.
struct worker_shared {
    std::int64_t n = 0;            ///< observations in the block
    std::int32_t one_at_a_time = 0; ///< replay mode: one compute call per observation
    std::int32_t status = 0;
    std::int64_t where = -1;
    std::int32_t slot = -1;
    std::atomic<std::int64_t> index{-1}; ///< replay mode: the observation being evaluated
    fault_record fault;
    char message[256] = {};
    char load_error[256] = {};
};

inline constexpr std::size_t worker_block_bytes = std::size_t{16} << 20;

} // namespace detail

/// A module loaded and evaluated in a sandboxed worker process. Not copyable; movable through
/// the owning handle. Calls are not thread-safe (one batch at a time).
class isolated_module {
public:
    isolated_module(const std::filesystem::path& so, const contract& c, int obs_dim, int act_dim, std::vector<std::string> names,
                    const sandbox_limits& limits)
        : path_(so), contract_(c.kind), obs_dim_(obs_dim), act_dim_(c.takes_action ? act_dim : 0), names_(std::move(names)),
          limits_(limits) {
        if (names_.empty() || static_cast<int>(names_.size()) > max_features + (c.takes_action ? 1 : 0))
            throw load_error("elemental.load.names", "a module needs 1.." + std::to_string(max_features) + " output names, got " +
                                                         std::to_string(names_.size()));
        for (const auto& n : names_) {
            packed_ += n;
            packed_.push_back('\0');
        }
        const std::size_t per_col = sizeof(float) * static_cast<std::size_t>(obs_dim_ + act_dim_ + num_outputs());
        capacity_ = std::max<std::int64_t>(1, static_cast<std::int64_t>(detail::worker_block_bytes / per_col));
        const std::size_t head = (sizeof(detail::worker_shared) + 63) / 64 * 64;
        bytes_ = head + static_cast<std::size_t>(capacity_) * per_col;
        void* p = ::mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
        if (p == MAP_FAILED) throw io_error("elemental.io.mmap", std::string("cannot map the worker's block: ") + std::strerror(errno));
        shared_ = new (p) detail::worker_shared;
        obs_ = reinterpret_cast<float*>(static_cast<char*>(p) + head);
        act_ = obs_ + capacity_ * obs_dim_;
        out_ = act_ + capacity_ * act_dim_;
        try {
            start();
        } catch (...) {
            stop();
            ::munmap(p, bytes_);
            throw;
        }
    }
    isolated_module(const isolated_module&) = delete;
    isolated_module& operator=(const isolated_module&) = delete;
    ~isolated_module() {
        stop();
        ::munmap(shared_, bytes_);
    }

    [[nodiscard]] int num_outputs() const noexcept { return static_cast<int>(names_.size()); }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
    [[nodiscard]] int obs_dim() const noexcept { return obs_dim_; }
    /// The worker's process id (0 when none is running, e.g. after a failure).
    [[nodiscard]] pid_t worker_pid() const noexcept { return pid_; }

    /// out (num_outputs x N) from obs (obs_dim x N) and, for the reward contract, act (act_dim x N).
    void run(const Eigen::MatrixXf& obs, const Eigen::MatrixXf* act, Eigen::MatrixXf& out) {
        if (!failure_.empty()) throw probe_error(failure_tag_, failure_);
        if (obs.rows() != obs_dim_)
            throw config_error("elemental.features.obs_shape", "observations have " + std::to_string(obs.rows()) +
                                                                   " rows, the module expects " + std::to_string(obs_dim_));
        if (act_dim_ > 0 && (act == nullptr || act->rows() != act_dim_ || act->cols() != obs.cols()))
            throw config_error("elemental.features.act_shape", "the reward module needs an act_dim x N action block");
        if (out.rows() != num_outputs() || out.cols() != obs.cols()) out.resize(num_outputs(), obs.cols());
        const std::int64_t n = obs.cols();
        for (std::int64_t c0 = 0; c0 < n; c0 += capacity_) {
            const std::int64_t m = std::min(capacity_, n - c0);
            std::memcpy(obs_, obs.data() + c0 * obs_dim_, sizeof(float) * static_cast<std::size_t>(m * obs_dim_));
            if (act_dim_ > 0)
                std::memcpy(act_, act->data() + c0 * act_dim_, sizeof(float) * static_cast<std::size_t>(m * act_dim_));
            shared_->n = m;
            shared_->one_at_a_time = 0;
            if (!round_trip()) locate_failure(c0, m, n);
            if (shared_->status != ELEMENTAL_STATUS_OK) {
                const std::string at = " on observation " + std::to_string(c0 + shared_->where) + " of the batch";
                detail::throw_module_status(shared_->status, shared_->slot, shared_->message, names_, at);
            }
            std::memcpy(out.data() + c0 * num_outputs(), out_, sizeof(float) * static_cast<std::size_t>(m * num_outputs()));
        }
    }

private:
    /// Forks a worker and waits until it has loaded the module; throws load_error if it cannot.
    void start() {
        int sv[2];
        if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
            throw io_error("elemental.io.socket", std::string("cannot create the worker's socket: ") + std::strerror(errno));
        const std::size_t as_now = detail::current_address_space();
        std::fflush(nullptr);
        const pid_t pid = ::fork();
        if (pid < 0) {
            ::close(sv[0]);
            ::close(sv[1]);
            throw io_error("elemental.io.fork", std::string("cannot fork the module's worker: ") + std::strerror(errno));
        }
        if (pid == 0) worker_main(sv[1], sv[0], as_now); // never returns
        ::close(sv[1]);
        fd_ = sv[0];
        pid_ = pid;
        // Each wait for the worker is bounded (a batch, or the start-up).
        const double wall = limits_.wall_seconds;
        timeval tv{};
        tv.tv_sec = static_cast<time_t>(wall);
        tv.tv_usec = static_cast<suseconds_t>((wall - std::floor(wall)) * 1e6);
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        char ready = 0;
        if (!receive(ready) || ready != 'r') {
            const std::string why = shared_->load_error[0] != 0 ? std::string(shared_->load_error) : "the worker did not start";
            stop();
            throw load_error("elemental.load.worker", "cannot load module " + path_.filename().string() + " in its worker: " +
                                                          detail::strip_paths(why));
        }
    }

    [[noreturn]] void worker_main(int fd, int other, std::size_t as_now) {
        ::close(other);
        if (fd < 3) fd = ::fcntl(fd, F_DUPFD, 3); // (a host without stdin) before 0..2 go to /dev/null
        detail::enter_child(limits_, as_now, false);
        // Nothing of the host's open files (other workers' sockets, logs) stays reachable.
        if (fd != 3) {
            ::dup2(fd, 3);
            fd = 3;
        }
        ::syscall(SYS_close_range, 4u, ~0u, 0u);
        auto fail = [&](const std::string& why) {
            detail::copy_message(shared_->load_error, sizeof shared_->load_error, why.c_str());
            ::_exit(2);
        };
        void* h = ::dlopen(path_.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (h == nullptr) {
            const char* e = ::dlerror();
            fail(e != nullptr ? e : "dlopen failed");
        }
        auto entry = reinterpret_cast<elemental_module_entry_fn>(::dlsym(h, ELEMENTAL_MODULE_ENTRY));
        const elemental_module_desc* d = entry != nullptr ? entry() : nullptr;
        if (d == nullptr || d->abi_version != ELEMENTAL_MODULE_ABI_VERSION || d->struct_size < sizeof(elemental_module_desc) ||
            d->contract != static_cast<int>(contract_) || d->obs_dim != obs_dim_ || d->act_dim != act_dim_ || d->compute == nullptr)
            fail("the file is not a contract-" + std::to_string(static_cast<int>(contract_)) + " module for obs_dim " +
                 std::to_string(obs_dim_));
        detail::catch_faults(&shared_->fault);
        sandbox_child sc;
        sc.out_fd = fd;
        sc.want_seccomp = limits_.seccomp;
        sc.seal();
        const char ready = 'r';
        if (::write(fd, &ready, 1) != 1) ::_exit(3);
        const int no = num_outputs();
        for (;;) {
            char cmd = 0;
            const ssize_t r = ::read(fd, &cmd, 1);
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0) ::_exit(0); // the host closed its end
            detail::worker_shared& s = *shared_;
            const std::int64_t n = s.n;
            if (s.one_at_a_time == 0) {
                s.status = d->compute(obs_, act_dim_ > 0 ? act_ : nullptr, n, packed_.data(), no, out_, &s.where, &s.slot, s.message,
                                      sizeof s.message);
            } else {
                s.status = ELEMENTAL_STATUS_OK;
                for (std::int64_t i = 0; i < n && s.status == ELEMENTAL_STATUS_OK; ++i) {
                    s.index.store(i, std::memory_order_release);
                    s.status = d->compute(obs_ + i * obs_dim_, act_dim_ > 0 ? act_ + i * act_dim_ : nullptr, 1, packed_.data(), no,
                                          out_ + i * no, &s.where, &s.slot, s.message, sizeof s.message);
                    if (s.status != ELEMENTAL_STATUS_OK) s.where = i;
                }
            }
            const char done = 'd';
            if (::write(fd, &done, 1) != 1) ::_exit(3);
        }
    }

    bool receive(char& c) {
        for (;;) {
            const ssize_t r = ::recv(fd_, &c, 1, 0);
            if (r == 1) return true;
            if (r < 0 && errno == EINTR) continue;
            return false; // end-of-file (the worker died) or the deadline (EAGAIN)
        }
    }

    /// One batch: true when the worker answered in time.
    bool round_trip() {
        const char go = 'b';
        if (::send(fd_, &go, 1, MSG_NOSIGNAL) != 1) return false;
        char done = 0;
        return receive(done) && done == 'd';
    }

    /// How the worker ended: kills it if it is still running (a hang) and reaps it.
    struct ending {
        int signal = 0;
        bool hung = false;
    };
    ending reap() {
        ending e;
        if (pid_ <= 0) return e;
        int status = 0;
        // It died (end-of-file) or it is late: a short grace for an exit in progress, then kill.
        pid_t w = 0;
        for (int k = 0; k < 50 && (w = ::waitpid(pid_, &status, WNOHANG)) == 0; ++k) ::usleep(1000);
        if (w == 0) {
            ::kill(pid_, SIGKILL);
            e.hung = true;
            while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
            }
        }
        if (!e.hung && WIFSIGNALED(status)) e.signal = WTERMSIG(status);
        if (e.hung) e.signal = 0;
        pid_ = 0;
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
        return e;
    }

    void stop() noexcept {
        if (pid_ > 0) {
            ::kill(pid_, SIGKILL);
            int status = 0;
            while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
            }
        }
        pid_ = 0;
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
    }

    /// The worker died or hung on the block [c0, c0 + m) of an n-observation batch: replay it one
    /// observation at a time in a fresh worker to name the observation, record the failure, throw.
    [[noreturn]] void locate_failure(std::int64_t c0, std::int64_t m, std::int64_t n) {
        const ending first = reap();
        std::int64_t at = -1;
        ending again;
        try {
            shared_->fault.signal.store(0);
            shared_->index.store(-1);
            start();
            shared_->n = m;
            shared_->one_at_a_time = 1;
            if (!round_trip()) {
                at = shared_->index.load(std::memory_order_acquire);
                again = reap();
            } else {
                stop();
            }
        } catch (const error&) {
            stop();
        }
        const int sig = again.signal != 0 || again.hung ? again.signal : first.signal;
        const bool hung = again.signal != 0 || again.hung ? again.hung : first.hung;
        std::string where_text;
        if (at >= 0 && at < m) {
            Eigen::Map<const Eigen::MatrixXf> block(obs_, obs_dim_, m);
            where_text = " on observation " + std::to_string(c0 + at) + " of a batch of " + std::to_string(n) + " (" +
                         detail::describe_obs(block, at) + ")";
        } else {
            where_text = " on a batch of " + std::to_string(n) + " observations (not again when replayed one at a time)";
        }
        if (hung) {
            failure_tag_ = "elemental.features.hang";
            failure_ = "the module did not finish within " + detail::fmt_float(static_cast<float>(limits_.wall_seconds)) +
                       " s of wall-clock time" + where_text + ", a state the probe never showed it; look for a loop that never ends.";
        } else {
            failure_tag_ = "elemental.features.crash";
            const bool null_read = shared_->fault.null_page(sig);
            // Said as the probe says it: the function stopped, where, and the usual cause.
            failure_ = "the function stopped" + where_text + ", a state the probe never showed it: the module " +
                       (sig != 0 ? "crashed with " + signal_name(sig) : std::string("ended without a signal")) +
                       (null_read ? std::string(" (a read or write through a null pointer)") : detail::signal_hint(sig, obs_dim_)) +
                       ". " + undefined_behaviour_cause + " on such a state; keep every branch valid for any value the observation can take.";
        }
        throw probe_error(failure_tag_, failure_);
    }

    std::filesystem::path path_;
    contract_kind contract_;
    int obs_dim_, act_dim_;
    std::vector<std::string> names_;
    std::string packed_;
    sandbox_limits limits_;
    std::int64_t capacity_ = 1;
    std::size_t bytes_ = 0;
    detail::worker_shared* shared_ = nullptr;
    float* obs_ = nullptr;
    float* act_ = nullptr;
    float* out_ = nullptr;
    int fd_ = -1;
    pid_t pid_ = 0;
    std::string failure_, failure_tag_;
};

} // namespace elemental
