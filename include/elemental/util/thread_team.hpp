#pragma once
/// \file
/// A fixed team of worker threads that run the same job on their own slice, in lock step with
/// the caller (who is member 0). Used by the vectorised environment so that every world lives
/// on, and is only ever touched by, the thread that built it.
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace elemental {

class thread_team {
public:
    /// `size` members in all, the calling thread included (size 1 = no extra threads).
    explicit thread_team(int size) : size_(size < 1 ? 1 : size) {
        for (int t = 1; t < size_; ++t) workers_.emplace_back([this, t] { loop(t); });
    }
    thread_team(const thread_team&) = delete;
    thread_team& operator=(const thread_team&) = delete;
    ~thread_team() {
        {
            std::lock_guard<std::mutex> lk(m_);
            stop_ = true;
            ++generation_;
        }
        cv_.notify_all();
        for (auto& w : workers_) w.join();
    }

    [[nodiscard]] int size() const noexcept { return size_; }

    /// Runs job(member) on every member and returns when all are done. An exception thrown by
    /// any member is rethrown here (the first one).
    void run(const std::function<void(int)>& job) {
        if (size_ == 1) {
            job(0);
            return;
        }
        {
            std::lock_guard<std::mutex> lk(m_);
            job_ = &job;
            pending_ = size_ - 1;
            error_ = nullptr;
            ++generation_;
        }
        cv_.notify_all();
        std::exception_ptr mine;
        try {
            job(0);
        } catch (...) {
            mine = std::current_exception();
        }
        std::unique_lock<std::mutex> lk(m_);
        done_cv_.wait(lk, [this] { return pending_ == 0; });
        job_ = nullptr;
        if (mine) std::rethrow_exception(mine);
        if (error_) std::rethrow_exception(error_);
    }

private:
    void loop(int member) {
        unsigned long seen = 0;
        for (;;) {
            const std::function<void(int)>* job = nullptr;
            {
                std::unique_lock<std::mutex> lk(m_);
                cv_.wait(lk, [&] { return generation_ != seen; });
                seen = generation_;
                if (stop_) return;
                job = job_;
            }
            std::exception_ptr err;
            try {
                (*job)(member);
            } catch (...) {
                err = std::current_exception();
            }
            std::lock_guard<std::mutex> lk(m_);
            if (err && !error_) error_ = err;
            if (--pending_ == 0) done_cv_.notify_one();
        }
    }

    int size_;
    std::vector<std::thread> workers_;
    std::mutex m_;
    std::condition_variable cv_, done_cv_;
    const std::function<void(int)>* job_ = nullptr;
    unsigned long generation_ = 0;
    int pending_ = 0;
    bool stop_ = false;
    std::exception_ptr error_;
};

} // namespace elemental
