#include "thermal_models/parallel.h"

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <functional>
#include <future>
#include <limits>
#include <memory>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace thermocal::models {
namespace {

/// What the threads share: the next index, the stop flag and the lowest-index failure.
struct Work {
  explicit Work(std::size_t items) : n(items) {}
  const std::size_t n;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::size_t error_index = std::numeric_limits<std::size_t>::max();
  std::exception_ptr error;

  /// The next index to run, or n when there is none or the work was stopped.
  std::size_t Take() {
    if (stop.load()) return n;
    const std::size_t i = next.fetch_add(1);
    return i < n ? i : n;
  }
  void Fail(std::size_t i, std::exception_ptr e) {
    {
      const std::lock_guard<std::mutex> lock(mutex);
      if (i < error_index) {
        error_index = i;
        error = std::move(e);
      }
    }
    stop = true;
  }
};

/// The threads of earlier ParallelFor calls, kept for the next ones. A streamed pass calls
/// ParallelFor once per window (about 800 times for a 24 h fit), and a new thread costs about
/// 100 µs of system time (clone, stack, guard page): kept threads take the next call's items
/// instead. An idle thread waits on its own slot; a call takes idle threads first and starts new
/// ones only for the rest, so a ParallelFor inside another never waits for a busy thread. The
/// number of threads is that of the most ever busy at once. The cache is never destroyed: its
/// idle threads wait until the process ends (no join at exit, nothing touched after main). A
/// forked child gets a new, empty cache (pthread_atfork): the parent's threads do not exist there.
class ThreadCache {
 public:
  static ThreadCache& Get() { return *Instance(); }

  /// Runs task() on an idle thread or a new one; false when no thread could be started (the
  /// task is then not run). task must not throw, and must call Idle() before it tells anyone it
  /// is done: the thread is then idle before its caller goes on, and the caller's next call
  /// takes it instead of starting another.
  static void Idle() {
    if (current_slot == nullptr) return;  // not a kept thread (RunAsync's fallback)
    ThreadCache& cache = Get();
    const std::lock_guard<std::mutex> lock(cache.mutex_);
    cache.idle_.push_back(current_slot);
  }

  bool Run(std::function<void()> task) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      Slot* s = idle_.back();
      idle_.pop_back();
      s->task = std::move(task);
      s->cv.notify_one();
      return true;
    }
    auto slot = std::make_unique<Slot>();
    slot->task = std::move(task);
    try {
      std::thread(&ThreadCache::Loop, this, slot.get()).detach();
    } catch (const std::system_error&) {
      return false;
    }
    slots_.push_back(std::move(slot));
    return true;
  }

 private:
  struct Slot {
    std::condition_variable cv;
    std::function<void()> task;  // guarded by mutex_; empty while idle
  };

  void Loop(Slot* s) {
    current_slot = s;
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      s->cv.wait(lock, [s] { return static_cast<bool>(s->task); });
      std::function<void()> task = std::move(s->task);
      s->task = nullptr;
      lock.unlock();
      task();  // it calls Idle() before it tells its caller it is done
      task = nullptr;
      lock.lock();
    }
  }

  static inline thread_local Slot* current_slot = nullptr;
  static ThreadCache*& Instance() {
    static ThreadCache* cache = [] {
      ::pthread_atfork(nullptr, nullptr, [] { Instance() = new ThreadCache; });  // the old leaks
      return new ThreadCache;
    }();
    return cache;
  }

  std::mutex mutex_;
  std::vector<Slot*> idle_;
  std::vector<std::unique_ptr<Slot>> slots_;
};

/// body(w) for w = first .. count - 1 on the cache's threads; stops at the first thread the
/// system refuses (the others carry the work). Waits for every one it started before it goes.
class Started {
 public:
  template <typename Body>
  Started(unsigned first, unsigned count, const Body& body) {
    for (unsigned w = first; w < count; ++w) {
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        ++running_;
      }
      bool ok = false;
      try {
        ok = ThreadCache::Get().Run([this, &body, w] {
          body(w);
          ThreadCache::Idle();
          const std::lock_guard<std::mutex> lock(mutex_);  // held while notifying: *this lives
          if (--running_ == 0) cv_.notify_all();
        });
      } catch (...) {  // std::bad_alloc: the threads started carry the work
      }
      if (!ok) {
        const std::lock_guard<std::mutex> lock(mutex_);
        --running_;
        break;
      }
      ++started_;
    }
  }
  ~Started() { Wait(); }
  Started(const Started&) = delete;
  Started& operator=(const Started&) = delete;

  unsigned started() const { return started_; }
  void Wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [this] { return running_ == 0; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  unsigned running_ = 0, started_ = 0;
};

}  // namespace

unsigned DefaultThreads() { return std::max(1u, std::thread::hardware_concurrency()); }

unsigned ParallelWorkers(std::size_t n, unsigned threads) {
  const unsigned t = threads == 0 ? DefaultThreads() : threads;
  return static_cast<unsigned>(std::max<std::size_t>(1, std::min<std::size_t>(n, t)));
}

void ParallelForIndexed(std::size_t n, unsigned threads,
                        const std::function<void(std::size_t, unsigned)>& fn) {
  if (n == 0) return;
  const unsigned nw = ParallelWorkers(n, threads);
  if (nw == 1) {
    for (std::size_t i = 0; i < n; ++i) fn(i, 0);
    return;
  }
  Work work(n);
  auto run = [&](unsigned w) {
    for (std::size_t i; (i = work.Take()) < n;) {
      try {
        fn(i, w);
      } catch (...) {
        work.Fail(i, std::current_exception());
      }
    }
  };
  {
    const Started others(1, nw, run);
    run(0);
  }  // waited for
  if (work.error) std::rethrow_exception(work.error);
}

void ParallelForOrdered(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& fn,
                        const std::function<void(std::size_t)>& done) {
  if (n == 0) return;
  const unsigned nw = ParallelWorkers(n, threads);
  auto sequential = [&] {
    for (std::size_t i = 0; i < n; ++i) {
      fn(i);
      done(i);
    }
  };
  if (nw == 1) return sequential();

  Work work(n);
  std::condition_variable finished_cv;
  std::vector<char> finished(n, 0);  // guarded by work.mutex
  std::vector<std::exception_ptr> errors(n);
  auto run = [&](unsigned) {
    for (std::size_t i; (i = work.Take()) < n;) {
      try {
        fn(i);
      } catch (...) {
        errors[i] = std::current_exception();
        work.stop = true;
      }
      {
        const std::lock_guard<std::mutex> lock(work.mutex);
        finished[i] = 1;
      }
      finished_cv.notify_all();
    }
  };
  Started workers(0, nw, run);
  if (workers.started() == 0) return sequential();

  std::exception_ptr error;
  for (std::size_t i = 0; i < n; ++i) {
    {
      // Item i was handed out before any later one, so it runs to the end even after a stop.
      std::unique_lock<std::mutex> lock(work.mutex);
      finished_cv.wait(lock, [&] { return finished[i] != 0; });
    }
    if (errors[i]) {
      error = errors[i];
      break;
    }
    try {
      done(i);
    } catch (...) {
      error = std::current_exception();
      break;
    }
  }
  work.stop = true;
  workers.Wait();
  if (error) std::rethrow_exception(error);
}

std::future<void> RunAsync(std::function<void()> fn) {
  struct Task {
    std::promise<void> promise;
    std::function<void()> fn;
  };
  auto t = std::make_shared<Task>();
  t->fn = std::move(fn);
  std::future<void> result = t->promise.get_future();
  auto run = [t](bool kept) {
    std::exception_ptr error;
    try {
      t->fn();
    } catch (...) {
      error = std::current_exception();
    }
    t->fn = nullptr;  // its captures go before anyone is told it is done
    if (kept) ThreadCache::Idle();  // the caller's next RunAsync takes this thread
    if (error)
      t->promise.set_exception(error);
    else
      t->promise.set_value();
  };
  bool started = false;
  try {
    started = ThreadCache::Get().Run([run] { run(true); });
  } catch (const std::bad_alloc&) {
  }
  if (!started) run(false);  // no thread: here, now
  return result;
}

}  // namespace thermocal::models
