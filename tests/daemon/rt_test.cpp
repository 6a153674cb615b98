#include <gtest/gtest.h>

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <memory>
#include <thread>

#include "daemon/rt/clock.h"
#include "daemon/rt/histogram.h"
#include "daemon/rt/mailbox.h"
#include "daemon/rt/rt_setup.h"
#include "daemon/rt/spsc_ring.h"

using namespace hdtorque::rt;

TEST(SpscRing, keeps_order_and_counts_drops_when_full) {
  SpscRing<int, 8> ring;  // holds 7
  for (int i = 0; i < 7; ++i) EXPECT_TRUE(ring.try_push(i));
  EXPECT_FALSE(ring.try_push(99));
  EXPECT_FALSE(ring.try_push(100));
  EXPECT_EQ(ring.drops(), 2u);
  int v = -1;
  for (int i = 0; i < 7; ++i) {
    ASSERT_TRUE(ring.try_pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.try_pop(v));
}

TEST(SpscRing, transfers_a_million_values_between_two_threads_in_order) {
  auto ring = std::make_unique<SpscRing<std::uint64_t, 1024>>();
  constexpr std::uint64_t kN = 1000000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kN;) {
      if (ring->try_push(i)) ++i;
    }
  });
  std::uint64_t expected = 0, v = 0;
  while (expected < kN) {
    if (ring->try_pop(v)) {
      ASSERT_EQ(v, expected);
      ++expected;
    }
  }
  producer.join();
}

TEST(Mailbox, reader_gets_newest_value_once) {
  Mailbox<double> mb;
  double v = 0;
  EXPECT_FALSE(mb.take(v));
  mb.publish(1.0);
  mb.publish(2.0);
  ASSERT_TRUE(mb.take(v));
  EXPECT_EQ(v, 2.0);
  EXPECT_EQ(mb.overwritten(), 1u);
  EXPECT_FALSE(mb.take(v));
  mb.publish(3.0);
  ASSERT_TRUE(mb.take(v));
  EXPECT_EQ(v, 3.0);
}

TEST(Mailbox, concurrent_reader_never_sees_a_torn_value) {
  struct Pair { std::uint64_t a, b; };
  Mailbox<Pair> mb;
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (std::uint64_t i = 1; i < 200000; ++i) mb.publish(Pair{i, ~i});
    done = true;
  });
  Pair p{};
  std::uint64_t last = 0, takes = 0;
  for (;;) {
    const bool finished = done.load();  // read before the take: a value published before `done`
    if (mb.take(p)) {           // is then seen by this take or an earlier one
      ASSERT_EQ(p.b, ~p.a);
      ASSERT_GT(p.a, last);  // never goes back in time
      last = p.a;
      ++takes;
    } else if (finished) {
      break;
    }
  }
  writer.join();
  EXPECT_GT(takes, 0u);
  EXPECT_EQ(last, 199999u);  // the newest value is never lost
}

TEST(LatencyHistogram, percentiles_of_a_known_distribution) {
  auto h = std::make_unique<LatencyHistogram>();
  // 990 samples at 10 us, 9 at 100 us, 1 at 5 ms.
  for (int i = 0; i < 990; ++i) h->record_from_rt(10'000);
  for (int i = 0; i < 9; ++i) h->record_from_rt(100'000);
  h->record_from_rt(5'000'000);
  const auto s = h->summary_non_rt();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_DOUBLE_EQ(s.min_us, 10.0);
  EXPECT_DOUBLE_EQ(s.max_us, 5000.0);
  EXPECT_NEAR(s.p50_us, 11.0, 1.0);
  EXPECT_NEAR(s.p99_us, 11.0, 1.0);     // 990th sample is still 10 us
  EXPECT_NEAR(s.p999_us, 101.0, 1.0);   // 999th is 100 us
  EXPECT_NEAR(s.avg_us, (990 * 10.0 + 9 * 100.0 + 5000.0) / 1000.0, 1e-9);
}

TEST(LatencyHistogram, rebin_puts_each_value_in_its_coarse_bin_and_keeps_the_total) {
  hdtorque::rt::LatencyHistogram h;
  const std::int64_t us = 1000;
  for (std::int64_t v : {3 * us, 9 * us, 10 * us, 150 * us, 999 * us, 25000 * us, 40000 * us}) h.record_from_rt(v);
  const std::uint64_t edges[] = {10, 100, 1000};
  std::uint64_t counts[4] = {99, 99, 99, 99};
  h.rebin_non_rt(edges, 3, counts);
  EXPECT_EQ(counts[0], 2u);  // 3, 9
  EXPECT_EQ(counts[1], 1u);  // 10
  EXPECT_EQ(counts[2], 2u);  // 150, 999
  EXPECT_EQ(counts[3], 2u);  // 25 ms, 40 ms (overflow bucket)
}

TEST(LatencyHistogram, overflow_reports_the_exact_max) {
  auto h = std::make_unique<LatencyHistogram>();
  h->record_from_rt(-5);  // clamped to 0
  h->record_from_rt(60'000'000);
  const auto s = h->summary_non_rt();
  EXPECT_DOUBLE_EQ(s.min_us, 0.0);
  EXPECT_DOUBLE_EQ(s.max_us, 60000.0);
  EXPECT_DOUBLE_EQ(s.p999_us, 60000.0);
}

TEST(PeriodicSchedule, skips_whole_periods_after_a_late_wakeup) {
  PeriodicSchedule s(1000, 100);
  std::uint64_t skipped = 0;
  EXPECT_EQ(s.advance(1010, skipped), 10);
  EXPECT_EQ(skipped, 0u);
  EXPECT_EQ(s.next_ns(), 1100);
  EXPECT_EQ(s.advance(1350, skipped), 250);  // woke 2.5 periods late
  EXPECT_EQ(skipped, 2u);
  EXPECT_EQ(s.next_ns(), 1400);
}

TEST(PeriodicWait, absolute_sleep_never_wakes_early) {
  const std::int64_t t = monotonic_ns() + 2'000'000;
  sleep_until_ns_from_rt(t);
  EXPECT_GE(monotonic_ns(), t);
}

TEST(RtSetup, bad_cpu_is_reported_with_the_reason) {
  const RtStep s = set_cpu_affinity_non_rt(4000);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.message.find("CPU 4000"), std::string::npos) << s.message;
}

TEST(RtSetup, out_of_range_priority_fails_and_zero_keeps_sched_other) {
  EXPECT_FALSE(set_fifo_priority_non_rt(150).ok);
  const RtStep zero = set_fifo_priority_non_rt(0);
  EXPECT_TRUE(zero.ok);
  EXPECT_NE(zero.message.find("SCHED_OTHER"), std::string::npos);
}

TEST(RtSetup, failures_list_names_each_failed_step) {
  RtSetupConfig cfg;
  cfg.priority = 0;
  cfg.lock_memory = false;
  cfg.cpu = 4000;
  cfg.thread_name = "hdt-test";
  std::thread t([&] {
    const RtSetupResult r = apply_rt_setup_non_rt(cfg);
    EXPECT_FALSE(r.all_ok());
    EXPECT_NE(r.failures().find("affinity: "), std::string::npos) << r.failures();
    EXPECT_EQ(r.failures().find("priority"), std::string::npos) << r.failures();
  });
  t.join();
}

// ---- the RT thread: stack size and signals -------------------------------------------------

namespace {
bool blocks(const sigset_t& set, int sig) { return sigismember(&set, sig) == 1; }
// Signals a thread can block: not SIGKILL/SIGSTOP, nor the ones the C library keeps for itself
// (between the classic signals and SIGRTMIN).
bool blockable(int sig) { return sig != SIGKILL && sig != SIGSTOP && (sig < 32 || sig >= SIGRTMIN); }
std::atomic<pthread_t> g_handler_thread{};
std::atomic<int> g_handled{0};
void record_handler_thread(int) {
  g_handler_thread.store(pthread_self());
  g_handled.fetch_add(1);
}
}  // namespace

TEST(RtThreadSignals, mask_blocks_every_asynchronous_signal_and_no_fault_signal) {
  const sigset_t m = rt_thread_signal_mask();
  for (int sig : {SIGTERM, SIGINT, SIGHUP, SIGQUIT, SIGPIPE, SIGALRM, SIGCHLD, SIGUSR1, SIGUSR2, SIGRTMIN})
    EXPECT_TRUE(blocks(m, sig)) << strsignal(sig);
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS}) EXPECT_FALSE(blocks(m, sig)) << strsignal(sig);
}

TEST(RtThreadSignals, thread_starts_with_the_mask_blocked_and_the_creator_keeps_its_own) {
  const sigset_t before = current_signal_mask();
  ASSERT_FALSE(blocks(before, SIGTERM));  // gtest's main thread blocks nothing
  sigset_t inside;
  sigemptyset(&inside);
  RtThread t(256 * 1024, [&] { inside = current_signal_mask(); });
  t.join();
  const sigset_t want = rt_thread_signal_mask();
  for (int sig = 1; sig <= SIGRTMAX; ++sig)
    if (blockable(sig)) {
      EXPECT_EQ(blocks(inside, sig), blocks(want, sig)) << "signal " << sig;
    }
  const sigset_t after = current_signal_mask();
  for (int sig = 1; sig <= SIGRTMAX; ++sig) EXPECT_EQ(blocks(after, sig), blocks(before, sig)) << "signal " << sig;
}

TEST(RtThreadSignals, a_signal_sent_to_the_process_is_handled_off_the_rt_thread) {
  struct sigaction sa {}, old {};
  sa.sa_handler = record_handler_thread;
  sigemptyset(&sa.sa_mask);
  ASSERT_EQ(sigaction(SIGUSR1, &sa, &old), 0);
  std::atomic<bool> stop{false}, running{false};
  pthread_t rt_id{};
  RtThread t(256 * 1024, [&] {
    rt_id = pthread_self();
    running = true;
    while (!stop.load()) {
    }
  });
  while (!running.load()) std::this_thread::yield();
  const int before = g_handled.load();
  for (int i = 0; i < 20; ++i) kill(getpid(), SIGUSR1);
  for (int i = 0; i < 1000 && g_handled.load() == before; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  stop = true;
  t.join();
  sigaction(SIGUSR1, &old, nullptr);
  ASSERT_GT(g_handled.load(), before);
  EXPECT_FALSE(pthread_equal(g_handler_thread.load(), rt_id));
  EXPECT_TRUE(pthread_equal(g_handler_thread.load(), pthread_self()));
}

TEST(RtThreadStack, thread_gets_the_configured_stack_and_prefaults_most_of_it_inside) {
  const std::size_t want = 512 * 1024;
  std::size_t got = 0, left = 0;
  RtStep step, too_much;
  RtThread t(want, [&] {
    pthread_attr_t a;
    if (pthread_getattr_np(pthread_self(), &a) == 0) {
      pthread_attr_getstacksize(&a, &got);
      pthread_attr_destroy(&a);
    }
    left = stack_left_non_rt();
#if defined(__SANITIZE_THREAD__)
    // ThreadSanitizer keeps its large per-thread state in thread-local storage, at the top of
    // the thread's stack: pre-fault what is left.
    const std::size_t limit = left - 64 * 1024;
#else
    const std::size_t limit = want - 64 * 1024;  // the configuration's limit (rt.stack_kib - 64)
#endif
    step = prefault_stack_non_rt(limit);
    too_much = prefault_stack_non_rt(want);  // refused, not a stack overflow
  });
  t.join();
  EXPECT_EQ(t.stack_bytes(), want);
  EXPECT_GE(got, want);
#if !defined(__SANITIZE_THREAD__)  // (glibc enlarges the stack by ThreadSanitizer's ~800 KiB of TLS)
  EXPECT_LT(got, want + 64 * 1024);
  EXPECT_GT(left, want - 64 * 1024);
#endif
  EXPECT_LT(left, got);
  EXPECT_TRUE(step.ok) << step.message;
  EXPECT_FALSE(too_much.ok);
  EXPECT_NE(too_much.message.find("KiB are left below this frame"), std::string::npos) << too_much.message;
  EXPECT_FALSE(t.joinable());
}

TEST(RtThreadStack, a_tiny_request_is_raised_to_the_system_minimum) {
  RtThread t(1, [] {});
  t.join();
  EXPECT_GE(t.stack_bytes(), static_cast<std::size_t>(sysconf(_SC_THREAD_STACK_MIN)));
}
