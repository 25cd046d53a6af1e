// ParallelFor / ParallelForOrdered (thermal_models/parallel.h): every index runs once, results do
// not depend on the thread count, and an exception thrown by a worker reaches the caller as its
// own type (std::invalid_argument and a custom type), the lowest throwing index's, for 1, 2 and 8
// threads, with the further work stopped. Also through FitStructureLag, whose threads used to let
// a std::invalid_argument from FitData::Check end the process in std::terminate.
#include "thermal_models/parallel.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <future>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "fit_test_util.h"
#include "thermal_models/structure_lag.h"

namespace thermocal::models {
namespace {

/// A type no library code throws: must come back as itself, with its payload.
struct CustomError {
  std::size_t index;
};

constexpr unsigned kThreadCounts[] = {1, 2, 8};

TEST(ParallelFor, RunsEveryIndexOnceWithAValidWorker) {
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    constexpr std::size_t kN = 1000;
    std::vector<std::atomic<int>> runs(kN);
    std::atomic<bool> bad_worker{false};
    const unsigned workers = ParallelWorkers(kN, threads);
    EXPECT_EQ(workers, threads);
    ParallelFor(kN, threads, [&](std::size_t i, unsigned w) {
      runs[i].fetch_add(1);
      if (w >= workers) bad_worker = true;
    });
    for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(runs[i].load(), 1) << i;
    EXPECT_FALSE(bad_worker);
  }
  EXPECT_EQ(ParallelWorkers(3, 8), 3u);  // never more workers than items
  EXPECT_EQ(ParallelWorkers(0, 8), 1u);
  EXPECT_GE(ParallelWorkers(100, 0), 1u);  // 0 = DefaultThreads()
  ParallelFor(0, 4, [](std::size_t) { FAIL() << "no items, no call"; });
}

// Each thread's count of the items it ran: a thread kept from an earlier call goes on counting.
thread_local std::size_t items_on_this_thread = 0;

TEST(ParallelFor, LaterCallsReuseTheThreadsOfEarlierOnes) {
  // A streamed pass calls ParallelFor once per window. With a new thread per call, no thread but
  // the caller would run items of more than one call; the kept threads run those of many.
  const std::thread::id caller = std::this_thread::get_id();
  constexpr int kCalls = 200;
  std::mutex mutex;
  std::size_t most = 0;  // the most items one worker thread (not the caller) has run so far
  for (int call = 0; call < kCalls; ++call) {
    std::atomic<int> arrived{0};
    ParallelFor(2, 2, [&](std::size_t) {
      // Both items wait for each other, so that each runs on its own thread.
      arrived.fetch_add(1);
      while (arrived.load() < 2) std::this_thread::yield();
      ++items_on_this_thread;
      if (std::this_thread::get_id() != caller) {
        const std::lock_guard<std::mutex> lock(mutex);
        most = std::max(most, items_on_this_thread);
      }
    });
  }
  EXPECT_GE(most, std::size_t{kCalls / 2});
}

TEST(ParallelFor, NestedCallsRunEveryIndexOnce) {
  // An item that calls ParallelFor itself must not wait for threads that are busy with the outer
  // call: the inner call starts new ones when no kept thread is idle.
  constexpr std::size_t kOuter = 6, kInner = 5;
  std::vector<std::atomic<int>> runs(kOuter * kInner);
  for (int repeat = 0; repeat < 20; ++repeat) {
    ParallelFor(kOuter, 3, [&](std::size_t i) {
      ParallelFor(kInner, 3, [&](std::size_t j) { runs[i * kInner + j].fetch_add(1); });
    });
  }
  for (std::size_t k = 0; k < runs.size(); ++k) EXPECT_EQ(runs[k].load(), 20) << k;
}

TEST(ParallelFor, AForkedChildRunsItsOwnThreads) {
  // The kept threads exist in the parent only: a child that uses ParallelFor after a fork (a
  // death test, a batch runner) must start its own instead of waiting for them.
  ParallelFor(4, 4, [](std::size_t) {});  // threads kept in the parent
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::alarm(20);  // a child waiting for the parent's threads ends by SIGALRM, not a hung test
    std::atomic<std::size_t> sum{0};
    ParallelFor(100, 4, [&](std::size_t i) { sum.fetch_add(i); });
    ::_exit(sum.load() == 4950 ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "the child ended by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

TEST(RunAsync, RunsOnAnotherThreadAndCarriesTheException) {
  const std::thread::id caller = std::this_thread::get_id();
  std::thread::id ran;
  std::future<void> f = RunAsync([&] { ran = std::this_thread::get_id(); });
  f.get();
  EXPECT_NE(ran, caller);
  std::future<void> g = RunAsync([] { throw CustomError{7}; });
  try {
    g.get();
    FAIL() << "no exception";
  } catch (const CustomError& e) {
    EXPECT_EQ(e.index, 7u);
  }
  // Many in a row, each waited for: the later ones take the thread the earlier ones left.
  std::atomic<int> sum{0};
  for (int i = 0; i < 100; ++i) RunAsync([&sum, i] { sum.fetch_add(i); }).get();
  EXPECT_EQ(sum.load(), 4950);
}

TEST(ParallelFor, ResultsDoNotDependOnTheThreadCount) {
  auto run = [](unsigned threads) {
    std::vector<double> out(257);
    ParallelFor(out.size(), threads, [&](std::size_t i) { out[i] = std::sin(0.1 * i) * i; });
    return out;
  };
  const std::vector<double> one = run(1);
  for (unsigned threads : {2u, 3u, 8u}) EXPECT_EQ(run(threads), one) << threads;
}

TEST(ParallelFor, AStandardExceptionReachesTheCallerAsItsType) {
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    try {
      ParallelFor(64, threads, [](std::size_t i) {
        if (i == 17) throw std::invalid_argument("item 17 is bad");
      });
      FAIL() << "no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_STREQ(e.what(), "item 17 is bad");
    }
  }
}

TEST(ParallelFor, ACustomExceptionReachesTheCallerAsItsType) {
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    try {
      ParallelFor(64, threads, [](std::size_t i, unsigned) {
        if (i == 40) throw CustomError{i};
      });
      FAIL() << "no exception";
    } catch (const CustomError& e) {
      EXPECT_EQ(e.index, 40u);
    }
  }
}

TEST(ParallelFor, TheLowestThrowingIndexWinsWhateverTheTiming) {
  // Every odd index from 7 on throws; the later ones finish first (the earlier ones sleep), so
  // "first in time" would be a high index. By index order it is 7, for every thread count.
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    for (int repeat = 0; repeat < 3; ++repeat) {
      try {
        ParallelFor(32, threads, [](std::size_t i) {
          if (i < 12) std::this_thread::sleep_for(std::chrono::milliseconds(12 - i));
          if (i >= 7 && i % 2 == 1) throw CustomError{i};
        });
        FAIL() << "no exception";
      } catch (const CustomError& e) {
        EXPECT_EQ(e.index, 7u);
      }
    }
  }
}

TEST(ParallelFor, AnExceptionStopsFurtherWork) {
  // Item 0 throws at once: after it, each thread finishes at most the item it holds, so at most
  // `threads` more items start (none with one thread).
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    std::atomic<std::size_t> started{0};
    EXPECT_THROW(ParallelFor(10000, threads,
                             [&](std::size_t i) {
                               started.fetch_add(1);
                               if (i == 0) throw std::runtime_error("stop");
                               std::this_thread::sleep_for(std::chrono::microseconds(200));
                             }),
                 std::runtime_error);
    EXPECT_LE(started.load(), 1u + threads);
  }
}

TEST(ParallelForOrdered, DoneRunsOnTheCallerInIndexOrder) {
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    const auto caller = std::this_thread::get_id();
    std::vector<int> value(50, 0);
    std::vector<std::size_t> order;
    bool off_thread = false, before_fn = false;
    ParallelForOrdered(
        value.size(), threads,
        [&](std::size_t i) {
          // Later items finish first: done must still come in order.
          std::this_thread::sleep_for(std::chrono::microseconds(50 * (50 - i)));
          value[i] = static_cast<int>(i * i);
        },
        [&](std::size_t i) {
          if (std::this_thread::get_id() != caller) off_thread = true;
          if (value[i] != static_cast<int>(i * i)) before_fn = true;
          order.push_back(i);
        });
    ASSERT_EQ(order.size(), value.size());
    for (std::size_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], i);
    EXPECT_FALSE(off_thread);
    EXPECT_FALSE(before_fn);
  }
}

TEST(ParallelForOrdered, AWorkerExceptionStopsAtItsIndexAndReachesTheCaller) {
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    std::vector<std::size_t> done;
    try {
      ParallelForOrdered(
          20, threads,
          [](std::size_t i) {
            if (i == 13) throw std::invalid_argument("13");
            if (i == 5) throw CustomError{5};
          },
          [&](std::size_t i) { done.push_back(i); });
      FAIL() << "no exception";
    } catch (const CustomError& e) {
      EXPECT_EQ(e.index, 5u);  // the lowest index, though 13 may have thrown first
    }
    ASSERT_EQ(done.size(), 5u);  // 0..4: every item before the failing one, nothing after
    for (std::size_t i = 0; i < done.size(); ++i) EXPECT_EQ(done[i], i);
  }
}

TEST(ParallelForOrdered, AnExceptionFromDoneReachesTheCallerAndStopsTheWork) {
  // Each item takes 1 ms, all 1000 would take 1000 / threads ms; the stop after done(2) leaves
  // most of them unstarted (the bound allows for a slow caller: 100 items).
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    std::atomic<std::size_t> started{0};
    EXPECT_THROW(ParallelForOrdered(
                     1000, threads,
                     [&](std::size_t) {
                       started.fetch_add(1);
                       std::this_thread::sleep_for(std::chrono::milliseconds(1));
                     },
                     [](std::size_t i) {
                       if (i == 2) throw std::invalid_argument("done 2");
                     }),
                 std::invalid_argument);
    EXPECT_LT(started.load(), 100u);
  }
}

TEST(ParallelFor, FitStructureLagReportsAWorkerExceptionInsteadOfTerminating) {
  // A channel with a non-finite observation: FitData::Check throws std::invalid_argument inside
  // the scoring threads. It used to reach std::terminate (jthreads without a catch); it must come
  // back to the caller as std::invalid_argument whatever the thread count, whichever channel.
  const testing::SyntheticRun run = testing::Generate(
      25, testing::ProfileA(), 1.0, [](double t, double, double) { return 1e-3 * t; }, 1e-3, 7);
  const FitData good = testing::Reduce(run, 30.0);
  FitData bad = good;
  bad.value[bad.size() / 2] = std::numeric_limits<double>::quiet_NaN();
  OffsetFitOptions o;
  o.max_rbf_count = 0;
  for (unsigned threads : kThreadCounts) {
    SCOPED_TRACE(threads);
    EXPECT_THROW(FitStructureLag({&good, &bad}, {0}, o, {}, threads), std::invalid_argument);
    EXPECT_THROW(FitStructureLag({&bad, &good, &good}, {0}, o, {}, threads), std::invalid_argument);
  }
}

}  // namespace
}  // namespace thermocal::models
