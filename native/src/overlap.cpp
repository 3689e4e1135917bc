// See overlap.hpp.
#include "overlap.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#if defined(__unix__) || defined(__APPLE__)
#include <pthread.h>
#endif

namespace dbfc {

namespace {

using Clock = std::chrono::steady_clock;

// Idle this long, the helper sleeps: a loop's physics steps come every few µs, its policy steps
// (Python between two loops) every ~100 µs.
constexpr auto kSpinFor = std::chrono::microseconds(500);

inline void relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#else
  std::this_thread::yield();
#endif
}

std::atomic<unsigned> fork_generation{1};

void count_forks() {
#if defined(__unix__) || defined(__APPLE__)
  static std::once_flag registered;
  std::call_once(registered, [] { pthread_atfork(nullptr, nullptr, [] { fork_generation.fetch_add(1); }); });
#endif
}

}  // namespace

struct PhysicsOverlap::Helper {
  enum State : int { kIdle, kPosted, kRunning, kDone, kStop };
  Job job = nullptr;
  void* context = nullptr;
  std::exception_ptr error;
  std::atomic<int> state{kIdle};
  std::atomic<bool> sleeping{false};
  std::mutex mutex;
  std::condition_variable wake;
  std::thread thread;

  Helper() : thread([this] { serve(); }) {}

  void run() {
    try {
      job(context);
    } catch (...) {
      error = std::current_exception();
    }
  }

  void serve() {
    auto last_work = Clock::now();
    unsigned spins = 0;
    for (;;) {
      int s = state.load(std::memory_order_acquire);
      if (s == kStop) return;
      if (s == kPosted) {
        if (state.compare_exchange_strong(s, kRunning, std::memory_order_acq_rel)) {
          run();
          state.store(kDone, std::memory_order_release);
          last_work = Clock::now();
        }
        continue;
      }
      if (++spins % 256 != 0) {
        relax();
        continue;
      }
      if (Clock::now() - last_work < kSpinFor) {
        if (spins % 4096 == 0) std::this_thread::yield();  // an oversubscribed machine: let others run
        continue;
      }
      std::unique_lock<std::mutex> lock(mutex);
      sleeping.store(true);  // seq_cst, with begin()'s state store: no lost wake-up
      wake.wait(lock, [this] {
        const int now = state.load();
        return now == kPosted || now == kStop;
      });
      sleeping.store(false);
      last_work = Clock::now();
    }
  }
};

PhysicsOverlap::Helper& PhysicsOverlap::helper() {
  const unsigned now = fork_generation.load();
  if (helper_ == nullptr || generation_ != now) {  // none yet, or the parent's (leaked: see overlap.hpp)
    count_forks();
    helper_ = new Helper;
    generation_ = now;
  }
  return *helper_;
}

PhysicsOverlap::~PhysicsOverlap() {
  if (helper_ == nullptr || generation_ != fork_generation.load()) return;
  {
    std::lock_guard<std::mutex> lock(helper_->mutex);
    helper_->state.store(Helper::kStop);
  }
  helper_->wake.notify_one();
  helper_->thread.join();
  delete helper_;
}

void PhysicsOverlap::begin(Job job, void* context) {
  Helper& h = helper();
  h.job = job;
  h.context = context;
  h.error = nullptr;
  h.state.store(Helper::kPosted);
  if (h.sleeping.load()) {
    std::lock_guard<std::mutex> lock(h.mutex);
    h.wake.notify_one();
  }
}

void PhysicsOverlap::join() {
  Helper& h = *helper_;
  int expected = Helper::kPosted;
  if (h.state.compare_exchange_strong(expected, Helper::kRunning)) {  // not picked up yet: run it here
    h.run();
  } else {
    // Running on the helper, or done: what it wrote is visible once kDone is read.
    unsigned spins = 0;
    while (h.state.load(std::memory_order_acquire) != Helper::kDone)
      if (++spins % 4096 == 0) std::this_thread::yield();
      else relax();
  }
  h.state.store(Helper::kIdle, std::memory_order_release);
  if (h.error) std::rethrow_exception(h.error);
}

}  // namespace dbfc
