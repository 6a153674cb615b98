// The exchange's memory files (daemon/exchange/exchange_segment.h) and the claim over a real control
// socket (ctl::ControlServer serving serve_exchange_request_non_rt), and the exchange across real
// processes: a forked child streams commands through include/hdtorque/client.h while this
// process plays the RT side (ExternalReference at 1 ms); the child is killed with SIGKILL
// (fallback), a new child takes over once the lease expired (resume). The Python client is run the
// same way with /usr/bin/python3. The seal tests try, as a client would, to truncate, grow, punch
// holes in and remap both files writable.
#include <gtest/gtest.h>
#include <grp.h>
#include <linux/falloc.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <memory>
#include <string>
#include <vector>

#include "hdtorque/client.h"
#include "daemon/ctl/control_server.h"
#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/exchange/freshness.h"
#include "daemon/law/external_reference.h"
#include "tests/support/exchange_test_service.h"

extern char** environ;

namespace ex = hdtorque::exchange;
using hdtorque::client::Client;

namespace {

std::string unique_instance(const char* tag) { return std::string("t") + tag + std::to_string(::getpid()); }

std::uint64_t now_ns() { return hdtorque::client::monotonic_ns(); }

void sleep_until(std::uint64_t t) {
  timespec ts{static_cast<time_t>(t / 1'000'000'000ull), static_cast<long>(t % 1'000'000'000ull)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

ex::FreshnessConfig loose_policy() {  // wide enough for a loaded 2-core machine
  ex::FreshnessConfig c;
  c.hold_cycles = 30;
  c.fallback_cycles = 100;
  c.resume_cycles = 5;
  c.ramp_cycles = 20;
  return c;
}

// The RT side of the tests: one 1 ms cycle of read -> freshness -> publish, through ExternalReference.
struct RtLoop {
  hdtorque::daemon::ExternalReference& x;
  std::uint64_t cycle = 0;
  std::uint64_t next = 0;
  std::vector<ex::FreshnessEvent> events;
  ex::FreshnessOutput last{};
  ex::CommandRead last_read{};

  explicit RtLoop(hdtorque::test::ExchangeService& s) : x(*s.x), next(now_ns()) {}

  const ex::FreshnessOutput& step() {
    next += 1'000'000;
    sleep_until(next);
    ++cycle;
    x.read_from_rt();
    last_read = x.last_read();
    last = x.step_from_rt(0.0);
    if (last.has_event) events.push_back(last.event);
    ex::State s;
    s.cycle = cycle;
    s.sync_time_ns = next;
    s.sensor_torque_nm = 0.5 * static_cast<double>(cycle);
    s.motor_position_rad = 0.001 * static_cast<double>(cycle);
    x.publish_from_rt(s, 0.0);
    return last;
  }
  // Steps until pred() or max cycles; true when pred() became true.
  template <typename P>
  bool run_until(P pred, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i)
      if (pred(step())) return true;
    return false;
  }
  std::uint64_t rejected(ex::Reject r) const { return x.counters_from_any().rejected[static_cast<std::size_t>(r)]; }
};

// Child body: claim (retrying while refused, up to 10 s) and stream r = base + 0.001 (seq mod 100)
// once per published cycle, forever.
[[noreturn]] void streaming_child(const std::string& instance, double base) {
  try {
    Client c = Client::open("axis0", instance);
    bool ok = false;
    for (int i = 0; i < 1000 && !ok; ++i) {
      ok = c.claim().ok;
      if (!ok) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!ok) ::_exit(3);
    std::uint64_t n = 0;
    for (;;) {
      if (!c.wait_next_cycle(std::chrono::milliseconds(200))) continue;
      c.write_reference(base + 0.001 * static_cast<double>(n % 100), 0.0, true);
      ++n;
    }
  } catch (...) {
    ::_exit(4);
  }
}

// The state file's descriptor as a client receives it.
int receive_state_fd(const std::string& socket_path) {
  auto r = hdtorque::client::detail::request(socket_path, "exchange open axis=axis0");
  EXPECT_TRUE(r.ok()) << r.status;
  return r.fd;
}

// A program started with its standard output in a temporary file; finish() waits for it (or kills
// it when it did not exit) and returns that output.
struct SpawnedWithOutput {
  pid_t pid = 0;
  int status = 0;
  bool exited = false;
  bool started = false;
  std::string path = "/tmp/hdt-example-XXXXXX";

  explicit SpawnedWithOutput(std::vector<std::string> args) {
    const int fd = ::mkstemp(path.data());
    if (fd < 0) return;
    std::vector<char*> argv;
    for (auto& s : args) argv.push_back(s.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd, 1);
    started = ::posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ) == 0;
    posix_spawn_file_actions_destroy(&fa);
    ::close(fd);
  }
  bool poll() { return exited = exited || ::waitpid(pid, &status, WNOHANG) == pid; }
  std::string finish() {
    if (!exited) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
    std::string text;
    if (std::FILE* f = std::fopen(path.c_str(), "r")) {
      char buf[512];
      while (std::fgets(buf, sizeof buf, f) != nullptr) text += buf;
      std::fclose(f);
    }
    ::unlink(path.c_str());
    return text;
  }
};

}  // namespace

TEST(ExchangeFiles, a_client_cannot_truncate_grow_punch_or_remap_writable_the_state_file_and_the_rt_side_keeps_writing) {
  const std::string inst = unique_instance("s");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  const int fd = receive_state_fd(svc.socket_path);
  ASSERT_GE(fd, 0);
  EXPECT_EQ(ex::seals_of_non_rt(fd) & static_cast<int>(ex::kRequiredSeals), static_cast<int>(ex::kRequiredSeals));
  errno = 0;
  EXPECT_NE(::ftruncate(fd, 0), 0);
  EXPECT_EQ(errno, EPERM) << "ftruncate to 0";
  EXPECT_NE(::ftruncate(fd, 64), 0);
  EXPECT_NE(::ftruncate(fd, 1 << 20), 0);
  EXPECT_EQ(errno, EPERM) << "ftruncate larger";
  EXPECT_NE(::fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, 0, sizeof(ex::Segment)), 0);
  EXPECT_EQ(errno, EPERM) << "fallocate PUNCH_HOLE";
  EXPECT_EQ(::mmap(nullptr, sizeof(ex::Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0), MAP_FAILED);
  EXPECT_EQ(errno, EPERM) << "writable shared mapping";
  EXPECT_NE(::fcntl(fd, F_ADD_SEALS, F_SEAL_WRITE), 0) << "seals cannot be changed (F_SEAL_SEAL)";
  void* ro = ::mmap(nullptr, sizeof(ex::Segment), PROT_READ, MAP_SHARED, fd, 0);
  ASSERT_NE(ro, MAP_FAILED);
  EXPECT_NE(::madvise(ro, 4096, MADV_REMOVE), 0) << "MADV_REMOVE through a read-only mapping";
  EXPECT_NE(::mprotect(ro, 4096, PROT_READ | PROT_WRITE), 0) << "mprotect to writable";
  // Through /proc the same file, the same seals.
  const std::string proc = "/proc/self/fd/" + std::to_string(fd);
  const int again = ::open(proc.c_str(), O_RDWR);
  if (again >= 0) {
    EXPECT_NE(::ftruncate(again, 0), 0);
    EXPECT_NE(::fallocate(again, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, 0, 4096), 0);
    ::close(again);
  }
  ::close(fd);
  // The RT side still writes and the client still reads whole states.
  for (int i = 0; i < 5; ++i) loop.step();
  const auto* seg = static_cast<const ex::Segment*>(ro);
  EXPECT_EQ(seg->header.magic.load(), ex::kMagic);
  EXPECT_EQ(seg->state.cycle.load(), loop.cycle);
  ::munmap(ro, sizeof(ex::Segment));
}

TEST(ExchangeFiles, the_command_file_keeps_its_writable_mapping_but_cannot_be_truncated_or_punched) {
  ex::SegmentResult c = ex::create_command_file_non_rt("default", "axis0");
  ASSERT_TRUE(c.ok) << c.message;
  const int fd = c.segment.fd();
  ex::Segment* w = c.segment.get();
  errno = 0;
  EXPECT_NE(::ftruncate(fd, 0), 0);
  EXPECT_EQ(errno, EPERM);
  EXPECT_NE(::fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, 0, sizeof(ex::Segment)), 0);
  EXPECT_EQ(errno, EPERM);
  EXPECT_NE(::madvise(w, 4096, MADV_REMOVE), 0) << "MADV_REMOVE through the writable mapping";
  EXPECT_EQ(errno, EPERM);
  EXPECT_EQ(::mmap(nullptr, sizeof(ex::Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0), MAP_FAILED);
  // The service's read-only mapping sees what the existing writable mapping writes.
  ex::SegmentResult r = ex::map_command_file_non_rt(fd, "axis0", false);
  ASSERT_TRUE(r.ok) << r.message;
  ex::Command cmd;
  cmd.reference_nm = 1.25;
  cmd.token = 77;
  ex::write_command(w->command, cmd);
  ex::Command got;
  std::uint64_t seq = 0;
  ASSERT_TRUE(ex::try_read_command(r.segment.get()->command, got, seq));
  EXPECT_EQ(got.reference_nm, 1.25);
  EXPECT_EQ(got.token, 77u);
}

TEST(ExchangeFiles, unsealed_foreign_or_wrong_sized_command_files_are_refused_naming_why) {
  // A memfd without the seals.
  const int m = ::memfd_create("x", MFD_ALLOW_SEALING);
  ASSERT_GE(m, 0);
  ASSERT_EQ(::ftruncate(m, sizeof(ex::Segment)), 0);
  ex::SegmentResult r = ex::map_command_file_non_rt(m, "axis0", false);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("F_SEAL_FUTURE_WRITE"), std::string::npos) << r.message;
  // Shrink-sealed only: still refused (holes could be punched).
  ASSERT_EQ(::fcntl(m, F_ADD_SEALS, F_SEAL_SHRINK | F_SEAL_GROW), 0);
  EXPECT_FALSE(ex::map_command_file_non_rt(m, "axis0", false).ok);
  ::close(m);
  // Wrong size, sealed.
  const int z = ::memfd_create("y", MFD_ALLOW_SEALING);
  ASSERT_EQ(::ftruncate(z, 64), 0);
  ASSERT_EQ(::fcntl(z, F_ADD_SEALS, static_cast<int>(ex::kRequiredSeals)), 0);
  r = ex::map_command_file_non_rt(z, "axis0", false);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("64 bytes"), std::string::npos) << r.message;
  ::close(z);
  // An ordinary file (anyone with write access could truncate it).
  char path[] = "/var/tmp/hdt-cmd-XXXXXX";
  const int f = ::mkstemp(path);
  ASSERT_GE(f, 0);
  ::unlink(path);
  ASSERT_EQ(::ftruncate(f, sizeof(ex::Segment)), 0);
  r = ex::map_command_file_non_rt(f, "axis0", false);
  EXPECT_FALSE(r.ok);
  ::close(f);
  // The right file for another axis.
  ex::SegmentResult other = ex::create_command_file_non_rt("default", "axis1");
  ASSERT_TRUE(other.ok);
  r = ex::map_command_file_non_rt(other.segment.fd(), "axis0", false);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("axis name"), std::string::npos) << r.message;
}

TEST(ExchangeClaim, a_second_claimant_is_refused_also_in_the_same_process_until_the_lease_expires) {
  const std::string inst = unique_instance("c");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  Client a = Client::open("axis0", inst);
  Client b = Client::open("axis0", inst);
  ASSERT_TRUE(a.claim().ok);
  const auto refused = b.claim();
  EXPECT_FALSE(refused.ok) << refused.message;
  EXPECT_EQ(refused.holder_pid, static_cast<std::uint32_t>(::getpid()));
  EXPECT_NE(refused.message.find("claimed by pid"), std::string::npos) << refused.message;
  EXPECT_FALSE(b.write_reference(9.0));
  // a streams: followed.
  ASSERT_TRUE(loop.run_until([&](const ex::FreshnessOutput& o) {
    a.write_reference(1.5);
    return o.source == ex::Source::external && !o.ramping;
  }, 2000));
  EXPECT_EQ(loop.last.reference_nm, 1.5);
  EXPECT_FALSE(b.claim().ok) << "refused while a's commands are fresh";
  // a goes silent: after the lease (150 cycles) b may claim; a's later writes are not read.
  for (int i = 0; i < 160; ++i) loop.step();
  const auto took = b.claim();
  ASSERT_TRUE(took.ok) << took.message;
  EXPECT_NE(took.message.find("lease"), std::string::npos) << took.message;
  ASSERT_TRUE(loop.run_until([&](const ex::FreshnessOutput& o) {
    a.write_reference(7.0);  // a still writes into its own file: nobody reads it
    b.write_reference(-2.0);
    return o.source == ex::Source::external && !o.ramping;
  }, 2000));
  EXPECT_EQ(loop.last.reference_nm, -2.0);
  EXPECT_NE(a.token(), b.token());
  EXPECT_EQ(loop.rejected(ex::Reject::not_owner), 0u);
  // b releases: the claim is free at once (no lease to wait for).
  b.release();
  Client c = Client::open("axis0", inst);
  EXPECT_TRUE(c.claim().ok);
}

TEST(ExchangeSlew, a_client_stepping_plus_minus_limit_each_cycle_moves_r_and_ff_at_most_slew_per_cycle) {
  ex::FreshnessConfig fc = loose_policy();
  fc.ramp_cycles = 0;
  fc.ref_slew_nm_per_cycle = 0.05;  // 50 Nm/s at 1 ms
  fc.ff_slew_nm_per_cycle = 0.02;   // 20 Nm/s at 1 ms
  hdtorque::test::ExchangeService svc(unique_instance("slew"), fc, 1000);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  Client c = Client::open("axis0", unique_instance("slew"));
  ASSERT_TRUE(c.claim().ok);
  double prev_r = 0.0, prev_ff = 0.0, max_dr = 0.0, max_dff = 0.0, max_r = 0.0;
  int external = 0;
  for (int k = 0; k < 200; ++k) {
    const double sign = (k % 2 == 0) ? 1.0 : -1.0;
    // The service's limit is 10 Nm: |r| = |ff| = 10 and r + ff = 0 pass validate_command.
    ASSERT_TRUE(c.write_reference(10.0 * sign, -10.0 * sign));
    svc.x->read_from_rt();
    ASSERT_EQ(svc.x->last_read().status, ex::ReadStatus::accepted) << "cycle " << k;
    const ex::FreshnessOutput o = svc.x->step_from_rt(0.0);
    if (o.source == ex::Source::external) {
      ++external;
      max_dr = std::max(max_dr, std::fabs(o.reference_nm - prev_r));
      max_dff = std::max(max_dff, std::fabs(o.feedforward_nm - prev_ff));
      max_r = std::max(max_r, std::fabs(o.reference_nm));
    }
    prev_r = o.reference_nm;
    prev_ff = o.feedforward_nm;
    svc.x->publish_from_rt(ex::State{}, 0.0);
  }
  ASSERT_GT(external, 150);
  EXPECT_LE(max_dr, 0.05 + 1e-12) << "reference change per cycle above the slew limit";
  EXPECT_LE(max_dff, 0.02 + 1e-12) << "feedforward change per cycle above the slew limit";
  EXPECT_GT(max_r, 0.0) << "the reference still follows the client";
  EXPECT_GE(svc.x->counters_from_any().slew_limited, static_cast<std::uint64_t>(external))
      << "every external cycle was cut, and counted";
}

TEST(ExchangeClient, write_reference_over_the_limit_is_reported_by_last_rejection_and_the_limit_is_published) {
  const std::string inst = unique_instance("lr");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 1000);  // torque limit 10 Nm
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  Client c = Client::open("axis0", inst);
  ASSERT_TRUE(c.claim().ok);
  EXPECT_DOUBLE_EQ(c.read_state().torque_limit_nm, 10.0) << "the service publishes the limit it checks";
  ASSERT_TRUE(c.write_reference(25.0));
  EXPECT_EQ(c.last_rejection(), ex::Reject::count) << "not read yet: nothing to report";
  loop.step();
  ASSERT_EQ(loop.last_read.status, ex::ReadStatus::rejected);
  EXPECT_EQ(c.last_rejection(), ex::Reject::over_limit);
  const double r = hdtorque::client::clip_to_limit(25.0, 40.0, c.read_state());
  EXPECT_DOUBLE_EQ(r, 10.0) << "clipped to the axis' limit, not to the caller's 40";
  EXPECT_DOUBLE_EQ(hdtorque::client::clip_to_limit(-25.0, 4.0, c.read_state()), -4.0);
  EXPECT_DOUBLE_EQ(hdtorque::client::clip_to_limit(std::nan(""), 4.0, c.read_state()), 0.0);
  ASSERT_TRUE(c.write_reference(r));
  loop.step();
  ASSERT_EQ(loop.last_read.status, ex::ReadStatus::accepted);
  EXPECT_EQ(c.last_rejection(), ex::Reject::count) << "the clipped command was accepted";
  ASSERT_TRUE(c.write_reference(1.0, 0.0, false));
  c.command_segment()->command.flags.store(0x80u);  // an unknown flag bit, after the write
  c.command_segment()->command.seq.fetch_add(2);
  loop.step();
  EXPECT_EQ(c.last_rejection(), ex::Reject::bad_flags) << "the reason is the one the service counted";
}

TEST(ExchangeTwoProcess, python_client_last_rejection_reports_a_command_over_the_limit) {
  const std::string inst = unique_instance("pr");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 1000);  // torque limit 10 Nm
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  const std::string script = std::string(HDT_SOURCE_DIR) + "/tests/exchange/python_client_check.py";
  const std::string client_dir = std::string(HDT_SOURCE_DIR) + "/clients/python";
  std::vector<std::string> args = {"/usr/bin/python3", script, client_dir, inst, "axis0", "rejection:10"};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t py = 0;
  ASSERT_EQ(::posix_spawn(&py, argv[0], nullptr, nullptr, argv.data(), environ), 0);
  int status = 0;
  bool exited = false;
  for (int i = 0; i < 30'000 && !exited; ++i) {
    loop.step();
    exited = ::waitpid(py, &status, WNOHANG) == py;
  }
  if (!exited) {
    ::kill(py, SIGKILL);
    ::waitpid(py, &status, 0);
  }
  ASSERT_TRUE(exited) << "python client did not finish in 30 s";
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "python client's own checks failed (its output is above)";
  EXPECT_GE(loop.rejected(ex::Reject::over_limit), 1u);
}

TEST(ExchangeClaim, a_command_with_another_token_is_rejected_as_not_owner) {
  const std::string inst = unique_instance("k");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  Client a = Client::open("axis0", inst);
  ASSERT_TRUE(a.claim().ok);
  ex::Command c;
  c.reference_nm = 3.0;
  c.client_seq = 1;
  c.token = a.token() ^ 1u;
  ex::write_command(a.command_segment()->command, c);
  loop.step();
  EXPECT_EQ(loop.rejected(ex::Reject::not_owner), 1u);
  EXPECT_NE(loop.last.source, ex::Source::external);
}

TEST(ExchangeClient, read_state_makes_a_bounded_number_of_attempts_against_a_writer_stuck_mid_write) {
  const std::string inst = unique_instance("b");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  Client a = Client::open("axis0", inst);
  ex::State s;
  ASSERT_TRUE(a.try_read_state(s));
  // The writer "preempted" mid-publication: seq odd for good.
  svc.seg.segment.get()->state.seq.store(svc.seg.segment.get()->state.seq.load() | 1u);
  EXPECT_FALSE(a.try_read_state(s));
  EXPECT_THROW((void)a.read_state(), hdtorque::client::ClientError);
  // kReadAttempts attempts of a few loads each: far below a 1 ms time-out. The fastest of several
  // tries is what the code costs; a single try may be preempted on a loaded machine, a time-out or
  // a sleep would make every try last at least that long.
  std::uint64_t fastest = ~std::uint64_t{0};
  for (int i = 0; i < 8; ++i) {
    const std::uint64_t t0 = now_ns();
    EXPECT_FALSE(a.try_read_state(s));
    fastest = std::min(fastest, now_ns() - t0);
  }
  EXPECT_LT(fastest, 500'000u);
}

TEST(ExchangeTwoProcess, sigkilled_client_falls_back_to_zero_and_a_restarted_client_resumes) {
  const std::string inst = unique_instance("p");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();

  const pid_t a = ::fork();
  ASSERT_GE(a, 0);
  if (a == 0) streaming_child(inst, 2.0);

  // 1. The child's commands become the reference.
  ASSERT_TRUE(loop.run_until([](const ex::FreshnessOutput& o) { return o.source == ex::Source::external && !o.ramping; }, 5000))
      << "child never became the external source";
  EXPECT_GE(loop.last.reference_nm, 2.0);
  EXPECT_LT(loop.last.reference_nm, 2.1);
  EXPECT_TRUE(loop.last.afc_on);
  {
    // A second client is refused while the child's claim is held, naming it.
    Client other = Client::open("axis0", inst);
    const auto cl = other.claim();
    EXPECT_FALSE(cl.ok);
    EXPECT_EQ(cl.holder_pid, static_cast<std::uint32_t>(a));
    EXPECT_FALSE(other.write_reference(9.0));
    const ex::State s = other.read_state();
    EXPECT_EQ(s.writer_pid, static_cast<std::uint32_t>(a));
    EXPECT_EQ(s.source, static_cast<std::uint32_t>(ex::Source::external));
  }

  // 2. SIGKILL: held, then zero-torque fallback reached through the ramp.
  ::kill(a, SIGKILL);
  ::waitpid(a, nullptr, 0);
  loop.events.clear();
  ASSERT_TRUE(loop.run_until([](const ex::FreshnessOutput& o) { return o.source == ex::Source::fallback; }, 500));
  ASSERT_TRUE(loop.run_until([](const ex::FreshnessOutput& o) { return !o.ramping; }, 100));
  EXPECT_EQ(loop.last.reference_nm, 0.0);
  ASSERT_EQ(loop.events.size(), 2u);
  EXPECT_EQ(loop.events[0].to, ex::Source::held);
  EXPECT_EQ(loop.events[1].to, ex::Source::fallback);
  EXPECT_EQ(loop.events[1].client_pid, static_cast<std::uint32_t>(a));

  // 3. A new client (new pid, new token, sequence from 0) takes the dead child's claim once its lease
  // expired (150 cycles without a fresh command) and resumes.
  const pid_t b = ::fork();
  ASSERT_GE(b, 0);
  if (b == 0) streaming_child(inst, -3.0);
  loop.events.clear();
  const bool resumed =
      loop.run_until([](const ex::FreshnessOutput& o) { return o.source == ex::Source::external && !o.ramping; }, 5000);
  const ex::State s = [&] {
    Client watcher = Client::open("axis0", inst);
    return watcher.read_state();
  }();
  ::kill(b, SIGKILL);
  ::waitpid(b, nullptr, 0);
  ASSERT_TRUE(resumed) << "restarted client never became the external source";
  EXPECT_LE(loop.last.reference_nm, -3.0 + 0.1);
  ASSERT_GE(loop.events.size(), 1u);
  EXPECT_EQ(loop.events[0].from, ex::Source::fallback);
  EXPECT_EQ(loop.events[0].to, ex::Source::external);
  EXPECT_EQ(loop.events[0].client_pid, static_cast<std::uint32_t>(b));
  EXPECT_EQ(s.writer_pid, static_cast<std::uint32_t>(b));
  EXPECT_GE(s.resume_switches, 2u);
  EXPECT_GE(s.stale_switches, 2u);
  EXPECT_LT(s.client_seq_seen, 5000u) << "the restarted client's sequence starts again from 0";
  for (std::size_t i = 0; i < ex::kRejectCount; ++i) EXPECT_EQ(s.rejected[i], 0u) << ex::reject_name(static_cast<ex::Reject>(i));
}

TEST(ExchangeTwoProcess, python_client_streams_commands_and_reads_whole_states) {
  const std::string inst = unique_instance("y");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();

  const std::string script = std::string(HDT_SOURCE_DIR) + "/tests/exchange/python_client_check.py";
  const std::string client_dir = std::string(HDT_SOURCE_DIR) + "/clients/python";
  const std::string n = "300";
  std::vector<std::string> args = {"/usr/bin/python3", script, client_dir, inst, "axis0", n};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t py = 0;
  ASSERT_EQ(::posix_spawn(&py, argv[0], nullptr, nullptr, argv.data(), environ), 0);

  int accepted = 0, mismatched = 0, rated = 0;
  std::uint64_t max_seq = 0;
  int status = 0;
  bool exited = false;
  for (int i = 0; i < 30'000 && !exited; ++i) {  // at most 30 s
    loop.step();
    if (loop.last_read.status == ex::ReadStatus::accepted) {
      const ex::Command& c = loop.last_read.command;
      ++accepted;
      max_seq = std::max(max_seq, c.client_seq);
      const double want = 0.01 * static_cast<double>(c.client_seq);
      const bool afc = (c.client_seq % 2) == 0;
      if (c.reference_nm != want || c.feedforward_nm != -0.5 * want || ((c.flags & ex::kFlagAfcOn) != 0) != afc ||
          c.client_pid != static_cast<std::uint32_t>(py))
        ++mismatched;
      // Every third command carries its slope (layout version 4: the preview block of its client_seq;
      // a command read while the next one's preview block is already written goes without it).
      const bool has_rate = (c.flags & ex::kFlagReferenceRate) != 0;
      if (has_rate) ++rated;
      if ((has_rate && ((c.client_seq % 3) != 0 || c.reference_rate_nm_s != 0.1 * static_cast<double>(c.client_seq))) ||
          c.layout_version != 4u)
        ++mismatched;
    }
    exited = ::waitpid(py, &status, WNOHANG) == py;
  }
  if (!exited) {
    ::kill(py, SIGKILL);
    ::waitpid(py, &status, 0);
  }
  ASSERT_TRUE(exited) << "python client did not finish in 30 s";
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "python client's own checks failed (its output is above)";
  EXPECT_EQ(mismatched, 0);
  EXPECT_EQ(max_seq, 299u);
  EXPECT_GE(accepted, 100);
  EXPECT_GE(rated, 20) << "commands taken with their slope";
  // Reject::torn (index 0) may count cycles that met the slow Python writer mid-write.
  for (std::size_t i = 1; i < ex::kRejectCount; ++i) EXPECT_EQ(loop.rejected(static_cast<ex::Reject>(i)), 0u) << i;
}

TEST(ExchangeTwoProcess, impedance_example_computes_its_reference_from_the_published_state) {
  const std::string inst = unique_instance("z");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);  // publishes θ = 0.001 · cycle, ω = 0
  loop.step();

  SpawnedWithOutput child(std::vector<std::string>{std::string(HDT_BIN_DIR) + "/hdtorque-impedance-example", "--instance", inst,
                                   "--axis", "axis0", "--k", "2", "--d", "0.5", "--target", "1",
                                   "--gravity", "0", "--limit", "20", "--seconds", "1.6"});
  ASSERT_TRUE(child.started);

  int accepted = 0, off = 0;
  for (int i = 0; i < 20'000 && !child.exited; ++i) {
    loop.step();
    if (loop.last_read.status == ex::ReadStatus::accepted) {
      ++accepted;
      // r = k (θ_target − θ) − d ω with θ of a cycle published at most 100 cycles ago (a loaded machine).
      const double theta_now = 0.001 * static_cast<double>(loop.cycle);
      const double r = loop.last_read.command.reference_nm;
      if (!(r >= 2.0 * (1.0 - theta_now) - 1e-9 && r <= 2.0 * (1.0 - theta_now + 0.100))) ++off;
    }
    child.poll();
  }
  const std::string text = child.finish();
  ASSERT_TRUE(child.exited) << "example did not stop after --seconds 1.6";
  EXPECT_TRUE(WIFEXITED(child.status) && WEXITSTATUS(child.status) == 0);
  EXPECT_GE(accepted, 300);
  EXPECT_EQ(off, 0) << "references not following k (target - theta)";
  EXPECT_NE(text.find("source external"), std::string::npos) << text;
}

TEST(ExchangeTwoProcess, impedance_example_clips_to_the_axis_limit_and_prints_source_and_rejections) {
  const std::string inst = unique_instance("ic");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);  // torque limit 10 Nm
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);  // publishes θ = 0.001 · cycle, ω = 0
  loop.step();

  // r = 0.5 (100 − θ) ≈ 50 Nm: above the service's 10 Nm, below the example's own --limit 40.
  SpawnedWithOutput child(std::vector<std::string>{std::string(HDT_BIN_DIR) + "/hdtorque-impedance-example", "--instance", inst,
                                   "--axis", "axis0", "--k", "0.5", "--d", "0", "--target", "100",
                                   "--gravity", "0", "--limit", "40", "--seconds", "1.6"});
  ASSERT_TRUE(child.started);

  int accepted = 0, at_limit = 0;
  for (int i = 0; i < 20'000 && !child.exited; ++i) {
    loop.step();
    if (loop.last_read.status == ex::ReadStatus::accepted) {
      ++accepted;
      if (loop.last_read.command.reference_nm == 10.0) ++at_limit;
    }
    child.poll();
  }
  const std::string text = child.finish();
  ASSERT_TRUE(child.exited) << "example did not stop after --seconds 1.6";
  EXPECT_TRUE(WIFEXITED(child.status) && WEXITSTATUS(child.status) == 0);
  EXPECT_EQ(loop.rejected(ex::Reject::over_limit), 0u) << "the example sent commands beyond the axis' limit";
  EXPECT_GE(accepted, 300);
  EXPECT_EQ(at_limit, accepted) << "every command clipped to the axis' 10 Nm";
  EXPECT_NE(text.find("source external"), std::string::npos) << text;
  EXPECT_NE(text.find("limit 10.000 Nm  rejected 0  last accepted"), std::string::npos) << text;
}

TEST(ExchangeTwoProcess, python_client_claim_is_refused_while_a_live_process_holds_it) {
  const std::string inst = unique_instance("r");
  hdtorque::test::ExchangeService svc(inst, loose_policy(), 150);
  ASSERT_TRUE(svc.seg.ok) << svc.seg.message;
  RtLoop loop(svc);
  loop.step();
  const pid_t holder = ::fork();
  ASSERT_GE(holder, 0);
  if (holder == 0) streaming_child(inst, 1.0);
  const bool claimed = loop.run_until(
      [&](const ex::FreshnessOutput&) { return loop.last_read.status == ex::ReadStatus::accepted; }, 5000);

  const std::string script = std::string(HDT_SOURCE_DIR) + "/tests/exchange/python_client_check.py";
  std::vector<std::string> args = {"/usr/bin/python3", script, std::string(HDT_SOURCE_DIR) + "/clients/python", inst,
                                   "axis0", "refused:" + std::to_string(holder)};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t py = 0;
  const int spawned = ::posix_spawn(&py, argv[0], nullptr, nullptr, argv.data(), environ);
  int status = 0;
  bool exited = false;
  for (int i = 0; i < 30'000 && spawned == 0 && !exited; ++i) {  // keep serving the child meanwhile
    loop.step();
    exited = ::waitpid(py, &status, WNOHANG) == py;
  }
  ::kill(holder, SIGKILL);
  ::waitpid(holder, nullptr, 0);
  ASSERT_TRUE(claimed) << "the C++ child never wrote a command";
  ASSERT_EQ(spawned, 0);
  ASSERT_TRUE(exited);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "see the python client's line above";
  EXPECT_EQ(loop.rejected(ex::Reject::not_owner), 0u);
}
