// The parallel loops on std::thread, for builds without TBB: a pool of
// hardware_concurrency() - 1 workers started on first use. A loop is a job of
// numbered chunks that the calling thread and the workers take in turn; the
// caller works on its own job until none is left, so a loop inside a loop, or two
// loops from two threads, always progress.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "boldcast/parallel.h"

namespace boldcast {

namespace {

struct Job {
    const std::function<void(int64_t)>* chunk = nullptr;  // valid while any chunk is unfinished
    int64_t count = 0;
    std::atomic<int64_t> next{0};
    std::mutex m;
    std::condition_variable finished;
    int64_t done = 0;  // under m
    std::exception_ptr error;  // the first, under m

    // Runs chunks until none is left to take.
    void work() {
        for (int64_t i; (i = next.fetch_add(1)) < count;) {
            std::exception_ptr e;
            try {
                (*chunk)(i);
            } catch (...) {
                e = std::current_exception();
            }
            std::lock_guard<std::mutex> lock(m);
            if (e && !error) error = e;
            if (++done == count) finished.notify_all();
        }
    }
};

class Pool {
public:
    static Pool& instance() {
        static Pool pool;
        return pool;
    }

    int threads() const { return static_cast<int>(workers_.size()) + 1; }

    void run(int64_t count, const std::function<void(int64_t)>& chunk) {
        if (count <= 0) return;
        if (workers_.empty() || count == 1) {
            for (int64_t i = 0; i < count; ++i) chunk(i);
            return;
        }
        auto job = std::make_shared<Job>();
        job->chunk = &chunk;
        job->count = count;
        {
            std::lock_guard<std::mutex> lock(m_);
            queue_.push_back(job);
        }
        wake_.notify_all();
        job->work();
        {
            std::unique_lock<std::mutex> lock(job->m);
            job->finished.wait(lock, [&] { return job->done == job->count; });
        }
        retire(job);
        if (job->error) std::rethrow_exception(job->error);
    }

    ~Pool() {
        {
            std::lock_guard<std::mutex> lock(m_);
            stop_ = true;
        }
        wake_.notify_all();
        for (std::thread& t : workers_) t.join();
    }

private:
    Pool() {
        const unsigned n = std::max(1u, std::thread::hardware_concurrency());
        for (unsigned i = 1; i < n; ++i) workers_.emplace_back([this] { loop(); });
    }

    void loop() {
        for (;;) {
            std::shared_ptr<Job> job;
            {
                std::unique_lock<std::mutex> lock(m_);
                wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
                if (stop_) return;
                job = queue_.front();
            }
            job->work();
            retire(job);
        }
    }

    // A job with no chunk left to take leaves the queue (whoever sees it first).
    void retire(const std::shared_ptr<Job>& job) {
        std::lock_guard<std::mutex> lock(m_);
        const auto it = std::find(queue_.begin(), queue_.end(), job);
        if (it != queue_.end()) queue_.erase(it);
    }

    std::vector<std::thread> workers_;
    std::mutex m_;
    std::condition_variable wake_;
    std::deque<std::shared_ptr<Job>> queue_;
    bool stop_ = false;
};

}  // namespace

void parallelChunks(int64_t begin, int64_t end, int64_t grain, const std::function<void(int64_t, int64_t)>& body) {
    if (begin >= end) return;
    Pool& pool = Pool::instance();
    const int64_t n = end - begin;
    // A few chunks per thread balance uneven bodies without many hand-overs.
    const int64_t size = std::max<int64_t>({grain, 1, (n + 4 * pool.threads() - 1) / (4 * pool.threads())});
    const int64_t chunks = (n + size - 1) / size;
    pool.run(chunks, [&](int64_t c) { body(begin + c * size, std::min(end, begin + (c + 1) * size)); });
}

void parallelTiles(int rowBegin, int rowEnd, int rowGrain, int colBegin, int colEnd, int colGrain,
                   const std::function<void(int, int, int, int)>& body) {
    if (rowBegin >= rowEnd || colBegin >= colEnd) return;
    const int rh = std::max(rowGrain, 1), cw = std::max(colGrain, 1);
    const int64_t across = (colEnd - colBegin + cw - 1) / cw;
    const int64_t down = (rowEnd - rowBegin + rh - 1) / rh;
    Pool::instance().run(across * down, [&](int64_t t) {
        const int r0 = rowBegin + static_cast<int>(t / across) * rh, c0 = colBegin + static_cast<int>(t % across) * cw;
        body(r0, std::min(rowEnd, r0 + rh), c0, std::min(colEnd, c0 + cw));
    });
}

}  // namespace boldcast
