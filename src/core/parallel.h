// One thread pool idiom for the whole library: f(i) for i in [0, n) on a few workers with
// dynamic assignment (an atomic index), the first exception stopping the hand-out and rethrown
// on the calling thread after every worker has joined, and an optional progress callback run
// on the calling thread while the workers run.  Results never depend on the number of threads
// as long as f(i) writes only to slot i.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace rcvs {

/// Runs f(i) for every i in [0, n) on max(1, min(threads, n)) workers.  If some f(i) throws, no
/// further index is started, the workers are joined and the first exception is rethrown.
/// `progress(done)`, if given, is called on the calling thread about every `period` while the
/// workers run (not after an exception) and once at the end with done = n.
template <class F>
void ParallelFor(int n, int threads, F&& f, const std::function<void(int done)>& progress = {},
                 std::chrono::milliseconds period = std::chrono::milliseconds(100)) {
  std::atomic<int> next{0}, done{0};
  std::atomic<bool> stop{false};
  std::exception_ptr first;
  std::mutex first_mutex;
  auto worker = [&] {
    for (int i = next++; i < n && !stop.load(); i = next++) {
      try {
        f(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(first_mutex);
        if (!first) first = std::current_exception();
        stop.store(true);
      }
      ++done;
    }
  };
  std::vector<std::thread> pool;
  const int workers = std::max(1, std::min(threads, n));
  for (int w = 0; w < workers; ++w) pool.emplace_back(worker);
  if (progress) {
    while (done.load() < n && !stop.load()) {
      progress(done.load());
      std::this_thread::sleep_for(period);
    }
  }
  for (auto& t : pool) t.join();
  if (first) std::rethrow_exception(first);
  if (progress) progress(n);
}

}  // namespace rcvs
