#pragma once
// A fixed set of worker threads for cider's parallelism inside one operation (a GEMM split by
// rows or columns, a layer norm split by columns), so that a learner on one thread of control
// uses every core it is given.
//
// Contract: run(parts, fn) calls fn(p) once for every p in [0, parts) and returns when all calls
// have returned; part 0 runs on the calling thread, part p on worker p - 1, so which thread runs
// which part is fixed (parts <= threads()). fn must not throw. One caller at a time: the pool
// serves one learner's thread (run() from two threads at once is a logic error, and so is run()
// from inside fn). A pool of 1 thread has no workers and runs fn(0) inline. Workers spin for a
// few tens of microseconds after a job (the next operation of an update follows within
// microseconds), then sleep until the next one.

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace cider {

class ThreadPool {
 public:
  // threads >= 1: the calling thread plus threads - 1 workers. 0 means one per hardware thread.
  explicit ThreadPool(int threads) : threads_(resolve(threads)) {
    for (int w = 1; w < threads_; ++w) workers_.emplace_back([this, w] { work(w); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true);
      generation_.fetch_add(1);
    }
    wake_.notify_all();
    for (std::thread& t : workers_) t.join();
  }

  int threads() const { return threads_; }

  template <class Fn>
  void run(int parts, Fn&& fn) {
    if (parts < 1 || parts > threads_)
      throw std::invalid_argument("ThreadPool::run: " + std::to_string(parts) + " parts for a pool of " +
                                  std::to_string(threads_) + " threads");
    if (parts == 1) {
      fn(0);
      return;
    }
    job_ = [](void* f, int p) { (*static_cast<std::remove_reference_t<Fn>*>(f))(p); };
    context_ = &fn;
    parts_ = parts;
    pending_.store(threads_ - 1);  // every worker acknowledges every job, so none reads the next one's fields early
    generation_.fetch_add(1);  // seq_cst, paired with the sleeper count below
    if (sleepers_.load() > 0) {
      std::lock_guard<std::mutex> lock(mutex_);
      wake_.notify_all();
    }
    fn(0);
    while (pending_.load(std::memory_order_acquire) != 0) {
    }
  }

 private:
  static int resolve(int threads) {
    if (threads < 0) throw std::invalid_argument("ThreadPool: threads must be >= 0 (0 = one per hardware thread), got " + std::to_string(threads));
    if (threads == 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
    return threads;
  }

  void work(int index) {
    std::uint64_t seen = 0;
    for (;;) {
      std::uint64_t now = generation_.load(std::memory_order_acquire);
      for (int spin = 0; now == seen && spin < kSpins; ++spin) now = generation_.load(std::memory_order_acquire);
      if (now == seen) {
        std::unique_lock<std::mutex> lock(mutex_);
        sleepers_.fetch_add(1);
        while ((now = generation_.load()) == seen) wake_.wait(lock);
        sleepers_.fetch_sub(1);
      }
      seen = now;
      if (stop_.load()) return;
      if (index < parts_) job_(context_, index);
      pending_.fetch_sub(1, std::memory_order_release);
    }
  }

  // ~50-100 us of plain loads. No pause instruction: in a virtual machine a loop of them can make
  // the hypervisor deschedule the waiting vCPU, which then starts the next part late (measured:
  // a distillation update on 2 threads took 1.01x one thread's time with pause, 0.66x without).
  static constexpr int kSpins = 1 << 17;

  int threads_;
  std::vector<std::thread> workers_;
  void (*job_)(void*, int) = nullptr;
  void* context_ = nullptr;
  int parts_ = 0;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<int> sleepers_{0};
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::condition_variable wake_;
};

// The half-open range [begin, end) of part p of `count` items cut into `parts` pieces whose
// boundaries are multiples of `align` (the last piece takes the rest).
struct PartRange {
  long long begin, end;
};
inline PartRange part_range(long long count, int parts, int p, long long align = 1) {
  const long long units = (count + align - 1) / align;
  const long long b = std::min(count, units * p / parts * align), e = p + 1 == parts ? count : std::min(count, units * (p + 1) / parts * align);
  return {b, e};
}

}  // namespace cider
