#pragma once
/// \file parallel.h
/// \brief The one thread pool of the code: ParallelFor over independent items, with the first
/// exception carried to the caller.
///
///   ParallelFor(n, threads, [&](std::size_t i) { out[i] = Work(in[i]); });
///   ParallelFor(n, threads, [&](std::size_t i, unsigned worker) { Use(scratch[worker], i); });
///   ParallelForOrdered(n, threads, work, [&](std::size_t i) { Report(out[i]); });
///
/// Items are handed out in increasing index order to up to `threads` threads (a shared counter;
/// the calling thread is one of them in ParallelFor). Each fn(i) must touch only its own results
/// (or its worker's scratch), so that results do not depend on the number of threads or on the
/// schedule.
///
/// Exceptions: when fn(i) throws, no further item is started; the items already running finish;
/// every thread is joined; then the exception of the LOWEST index that threw is rethrown on the
/// caller, as its own type. That is the exception a sequential loop would have thrown (every
/// index below a failing one was handed out before it, so it ran), whatever the thread count and
/// the timing. Nothing ever reaches std::terminate.
///
/// The threads are kept for the next calls (a streamed pass calls ParallelFor once per window):
/// a call takes idle kept threads first and starts new ones only when none is idle, so a
/// ParallelFor inside another one never waits for a busy thread.
///
/// RunAsync(fn) runs fn() on one of those kept threads and returns its future (get() rethrows
/// fn's exception): std::async without a new thread per call.
///
/// ParallelForOrdered also calls done(i) on the CALLING thread for i = 0, 1, 2, ... in order, each
/// as soon as fn(0) .. fn(i) have returned (the calling thread only coordinates; `threads` workers
/// run fn). done(i) is called only when fn(0) .. fn(i) all succeeded; an exception from done(i)
/// stops the work the same way and is rethrown. This keeps progress messages and result handling
/// in the order of a sequential run.
///
/// threads == 0 means DefaultThreads(). With one thread (or one item) everything runs on the
/// calling thread, in order, with no thread started. If a thread cannot be started
/// (std::system_error), the work runs on the threads that could.

#include <cstddef>
#include <functional>
#include <future>
#include <type_traits>
#include <utility>

namespace thermocal::models {

/// std::thread::hardware_concurrency(), at least 1.
unsigned DefaultThreads();

/// Threads ParallelFor uses for `n` items: min(n, threads) (threads 0 = DefaultThreads()), at
/// least 1. Workers are numbered 0 .. ParallelWorkers(n, threads) - 1.
unsigned ParallelWorkers(std::size_t n, unsigned threads);

/// fn(index, worker) for every index in [0, n); see the file comment.
void ParallelForIndexed(std::size_t n, unsigned threads,
                        const std::function<void(std::size_t index, unsigned worker)>& fn);

/// fn(i) or fn(i, worker) for every i in [0, n) on up to `threads` threads; the lowest-index
/// exception is rethrown after all threads are joined.
template <typename Fn>
void ParallelFor(std::size_t n, unsigned threads, Fn&& fn) {
  if constexpr (std::is_invocable_v<Fn&, std::size_t, unsigned>) {
    ParallelForIndexed(n, threads, std::forward<Fn>(fn));
  } else {
    static_assert(std::is_invocable_v<Fn&, std::size_t>,
                  "ParallelFor: fn must be callable as fn(i) or fn(i, worker)");
    ParallelForIndexed(n, threads, [&fn](std::size_t i, unsigned) { fn(i); });
  }
}

/// fn(i) on up to `threads` worker threads, done(i) on the calling thread in index order; see the
/// file comment.
void ParallelForOrdered(std::size_t n, unsigned threads,
                        const std::function<void(std::size_t index)>& fn,
                        const std::function<void(std::size_t index)>& done);

/// fn() on a kept thread (see the file comment); when no thread can be started, fn() runs on the
/// calling thread before RunAsync returns. Its result, or its exception, is the future's.
std::future<void> RunAsync(std::function<void()> fn);

}  // namespace thermocal::models
