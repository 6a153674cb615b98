// Segment set-up (daemon/exchange/exchange_segment.h) on the real /dev/shm, and the exchange across
// real processes: a forked child streams commands through clients/cpp/hdtorque_client.h while this
// process plays the RT side (ExchangeRt + freshness policy at 1 ms); the child is killed with
// SIGKILL (fallback), a new child takes over (resume). The Python client is run the same way with
// /usr/bin/python3.
#include <gtest/gtest.h>
#include <grp.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <string>
#include <vector>

#include "clients/cpp/hdtorque_client.h"
#include "daemon/exchange/exchange_rt.h"
#include "daemon/exchange/exchange_segment.h"
#include "daemon/exchange/freshness.h"

extern char** environ;

namespace ex = hdtorque::exchange;
using hdtorque::client::Client;

namespace {

std::string unique_instance(const char* tag) { return std::string("t") + tag + std::to_string(::getpid()); }

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

std::string my_group() {
  const struct group* g = ::getgrgid(::getegid());
  return g != nullptr ? g->gr_name : "";
}

ex::SegmentConfig cfg_for(const std::string& instance, const std::string& axis = "axis0") {
  ex::SegmentConfig c;
  c.instance = instance;
  c.axis = axis;
  c.group = my_group();
  c.mode = 0660;
  return c;
}

// Writes a file that looks like one of our segments, created by `creator`.
void write_fake_segment(const std::string& name, pid_t creator, bool our_magic) {
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_RDWR | O_TRUNC, 0600);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::ftruncate(fd, sizeof(ex::Segment)), 0);
  void* p = ::mmap(nullptr, sizeof(ex::Segment), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ASSERT_NE(p, MAP_FAILED);
  auto* seg = new (p) ex::Segment{};
  ex::initialise_segment_non_rt(*seg, "axis0", 1'000'000);
  seg->header.creator_pid = static_cast<std::uint32_t>(creator);
  if (!our_magic) seg->header.magic.store(7);
  ::munmap(p, sizeof(ex::Segment));
  ::close(fd);
}

pid_t dead_pid() {
  const pid_t c = ::fork();
  if (c == 0) ::_exit(0);
  ::waitpid(c, nullptr, 0);
  return c;
}

std::uint64_t now_ns() { return hdtorque::client::monotonic_ns(); }

void sleep_until(std::uint64_t t) {
  timespec ts{static_cast<time_t>(t / 1'000'000'000ull), static_cast<long>(t % 1'000'000'000ull)};
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// Child body: claim and stream r = base + 0.001 (seq mod 100) once per published cycle, forever.
[[noreturn]] void streaming_child(const std::string& instance, double base) {
  try {
    Client c = Client::open("axis0", instance);
    if (!c.claim().ok) ::_exit(3);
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

// The RT side of the tests: one 1 ms cycle of read -> freshness -> publish.
struct RtLoop {
  ex::Segment* seg;
  ex::ExchangeRt rt;
  ex::FreshnessConfig fc;
  ex::FreshnessState fs;
  std::uint64_t cycle = 0;
  std::uint64_t next = 0;
  std::vector<ex::FreshnessEvent> events;
  ex::FreshnessOutput last{};
  ex::CommandRead last_read{};

  RtLoop(ex::Segment* s, ex::FreshnessConfig c) : seg(s), rt(s, 10.0), fc(c), fs(ex::freshness_init(c)), next(now_ns()) {}

  const ex::FreshnessOutput& step() {
    next += 1'000'000;
    sleep_until(next);
    ++cycle;
    last_read = rt.read_command_from_rt();
    ex::FreshnessInput in;
    in.new_command = last_read.status == ex::ReadStatus::accepted;
    in.command = last_read.command;
    last = ex::freshness_step_from_rt(fc, fs, in);
    if (last.has_event) events.push_back(last.event);
    ex::State s;
    s.cycle = cycle;
    s.sync_time_ns = next;
    s.sensor_torque_nm = 0.5 * static_cast<double>(cycle);
    s.motor_position_rad = 0.001 * static_cast<double>(cycle);
    s.reference_nm = last.reference_nm;
    s.source = static_cast<std::uint32_t>(last.source);
    s.stale_switches = fs.to_held + fs.to_safe;
    s.resume_switches = fs.to_external;
    s.client_seq_seen = fs.last_seq;
    rt.publish_state_from_rt(s);
    return last;
  }
  // Steps until pred() or max cycles; true when pred() became true.
  template <typename P>
  bool run_until(P pred, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i)
      if (pred(step())) return true;
    return false;
  }
};

ex::FreshnessConfig loose_policy() {  // wide enough for a loaded 2-core machine
  ex::FreshnessConfig c;
  c.hold_cycles = 30;
  c.fallback_cycles = 100;
  c.resume_cycles = 5;
  c.ramp_cycles = 20;
  return c;
}

}  // namespace

TEST(ExchangeSegment, create_sets_group_and_mode_and_an_opener_sees_the_header) {
  const std::string inst = unique_instance("a");
  ex::SegmentConfig c = cfg_for(inst);
  c.mode = 0640;
  c.period_ns = 500'000;
  ex::SegmentResult r = ex::create_segment_non_rt(c);
  ASSERT_TRUE(r.ok) << r.message;
  const std::string path = "/dev/shm/hdtorque." + inst + ".axis0";
  EXPECT_EQ(r.segment.path(), path);
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640u);
  EXPECT_EQ(st.st_gid, ::getegid());
  EXPECT_GE(static_cast<std::size_t>(st.st_size), sizeof(ex::Segment));
  ex::SegmentResult o = ex::open_segment_non_rt(inst, "axis0");
  ASSERT_TRUE(o.ok) << o.message;
  EXPECT_EQ(o.segment.get()->header.period_ns, 500'000u);
  EXPECT_EQ(o.segment.get()->header.creator_pid, static_cast<std::uint32_t>(::getpid()));
  EXPECT_STREQ(o.segment.get()->header.axis_name, "axis0");
  // Both mappings are the same memory.
  r.segment.get()->state.cycle.store(1234);
  EXPECT_EQ(o.segment.get()->state.cycle.load(), 1234u);
}

TEST(ExchangeSegment, creator_unlinks_the_segment_when_destroyed) {
  const std::string inst = unique_instance("b");
  const std::string path = "/dev/shm/hdtorque." + inst + ".axis0";
  {
    ex::SegmentResult r = ex::create_segment_non_rt(cfg_for(inst));
    ASSERT_TRUE(r.ok) << r.message;
    ex::ExchangeSegment moved = std::move(r.segment);
    EXPECT_TRUE(exists(path));
  }
  EXPECT_FALSE(exists(path));
}

TEST(ExchangeSegment, unknown_group_is_refused_with_its_name) {
  ex::SegmentConfig c = cfg_for(unique_instance("c"));
  c.group = "no-such-group-hdt";
  const ex::SegmentResult r = ex::create_segment_non_rt(c);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("no-such-group-hdt"), std::string::npos) << r.message;
  EXPECT_FALSE(exists("/dev/shm/hdtorque." + c.instance + ".axis0"));
}

TEST(ExchangeSegment, bad_names_and_mode_bits_are_refused) {
  ex::SegmentConfig c = cfg_for("x/y");
  EXPECT_FALSE(ex::create_segment_non_rt(c).ok);
  c = cfg_for(unique_instance("d"));
  c.mode = 04660;
  const ex::SegmentResult r = ex::create_segment_non_rt(c);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("mode"), std::string::npos) << r.message;
}

TEST(ExchangeSegment, stale_segment_of_a_dead_creator_is_replaced) {
  const std::string inst = unique_instance("e");
  write_fake_segment("/hdtorque." + inst + ".axis0", dead_pid(), true);
  ex::SegmentResult r = ex::create_segment_non_rt(cfg_for(inst));
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.segment.get()->header.creator_pid, static_cast<std::uint32_t>(::getpid()));
}

TEST(ExchangeSegment, segment_served_by_a_live_process_is_not_taken_over) {
  const std::string inst = unique_instance("f");
  const std::string name = "/hdtorque." + inst + ".axis0";
  write_fake_segment(name, ::getppid(), true);
  const ex::SegmentResult r = ex::create_segment_non_rt(cfg_for(inst));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("pid " + std::to_string(::getppid())), std::string::npos) << r.message;
  ::shm_unlink(name.c_str());
}

TEST(ExchangeSegment, foreign_file_with_the_name_is_not_deleted) {
  const std::string inst = unique_instance("g");
  const std::string name = "/hdtorque." + inst + ".axis0";
  write_fake_segment(name, dead_pid(), false);
  const ex::SegmentResult r = ex::create_segment_non_rt(cfg_for(inst));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("not a stale exchange segment"), std::string::npos) << r.message;
  EXPECT_TRUE(exists("/dev/shm" + name));
  ::shm_unlink(name.c_str());
}

TEST(ExchangeSegment, open_names_a_missing_segment_and_a_wrong_axis) {
  const ex::SegmentResult missing = ex::open_segment_non_rt(unique_instance("h"), "axis0");
  EXPECT_FALSE(missing.ok);
  EXPECT_NE(missing.message.find("No such file"), std::string::npos) << missing.message;
  const std::string inst = unique_instance("i");
  ex::SegmentResult r = ex::create_segment_non_rt(cfg_for(inst, "axis1"));
  ASSERT_TRUE(r.ok) << r.message;
  std::strcpy(r.segment.get()->header.axis_name, "axis2");
  const ex::SegmentResult wrong = ex::open_segment_non_rt(inst, "axis1");
  EXPECT_FALSE(wrong.ok);
  EXPECT_NE(wrong.message.find("axis name"), std::string::npos) << wrong.message;
  EXPECT_THROW(Client::open("axis1", inst), hdtorque::client::ClientError);
}

TEST(ExchangeTwoProcess, sigkilled_client_falls_back_to_zero_and_a_restarted_client_resumes) {
  const std::string inst = unique_instance("p");
  ex::SegmentResult seg = ex::create_segment_non_rt(cfg_for(inst));
  ASSERT_TRUE(seg.ok) << seg.message;
  RtLoop loop(seg.segment.get(), loose_policy());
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
    // A second client is refused while the child lives, naming it.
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

  // 3. A new client (new pid, sequence from 0) takes the dead child's claim and resumes.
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
  ex::SegmentResult seg = ex::create_segment_non_rt(cfg_for(inst));
  ASSERT_TRUE(seg.ok) << seg.message;
  RtLoop loop(seg.segment.get(), loose_policy());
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

  int accepted = 0, mismatched = 0;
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
  // Reject::torn (index 0) may count cycles that met the slow Python writer mid-write.
  for (std::size_t i = 1; i < ex::kRejectCount; ++i) EXPECT_EQ(loop.rt.rejected(static_cast<ex::Reject>(i)), 0u) << i;
}

TEST(ExchangeTwoProcess, impedance_example_computes_its_reference_from_the_published_state) {
  const std::string inst = unique_instance("z");
  ex::SegmentResult seg = ex::create_segment_non_rt(cfg_for(inst));
  ASSERT_TRUE(seg.ok) << seg.message;
  RtLoop loop(seg.segment.get(), loose_policy());  // publishes θ = 0.001 · cycle, ω = 0
  loop.step();

  char out_path[] = "/tmp/hdt-impedance-XXXXXX";
  const int out_fd = ::mkstemp(out_path);
  ASSERT_GE(out_fd, 0);
  std::vector<std::string> args = {std::string(HDT_BIN_DIR) + "/hdtorque-impedance-example", "--instance", inst,
                                   "--axis", "axis0", "--k", "2", "--d", "0.5", "--target", "1",
                                   "--gravity", "0", "--limit", "20", "--seconds", "1.6"};
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, out_fd, 1);
  pid_t child = 0;
  ASSERT_EQ(::posix_spawn(&child, argv[0], &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  ::close(out_fd);

  int accepted = 0, off = 0, status = 0;
  bool exited = false;
  for (int i = 0; i < 20'000 && !exited; ++i) {
    loop.step();
    if (loop.last_read.status == ex::ReadStatus::accepted) {
      ++accepted;
      // r = k (θ_target − θ) − d ω with θ of a cycle published at most 100 cycles ago (a loaded machine).
      const double theta_now = 0.001 * static_cast<double>(loop.cycle);
      const double r = loop.last_read.command.reference_nm;
      if (!(r >= 2.0 * (1.0 - theta_now) - 1e-9 && r <= 2.0 * (1.0 - theta_now + 0.100))) ++off;
    }
    exited = ::waitpid(child, &status, WNOHANG) == child;
  }
  if (!exited) {
    ::kill(child, SIGKILL);
    ::waitpid(child, &status, 0);
  }
  std::FILE* f = std::fopen(out_path, "r");
  ASSERT_NE(f, nullptr);
  std::string text;
  char buf[512];
  while (std::fgets(buf, sizeof buf, f) != nullptr) text += buf;
  std::fclose(f);
  ::unlink(out_path);
  ASSERT_TRUE(exited) << "example did not stop after --seconds 1.6";
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_GE(accepted, 300);
  EXPECT_EQ(off, 0) << "references not following k (target - theta)";
  EXPECT_NE(text.find("source external"), std::string::npos) << text;
}

TEST(ExchangeTwoProcess, python_client_claim_is_refused_while_a_live_process_holds_it) {
  const std::string inst = unique_instance("r");
  ex::SegmentResult seg = ex::create_segment_non_rt(cfg_for(inst));
  ASSERT_TRUE(seg.ok) << seg.message;
  RtLoop loop(seg.segment.get(), loose_policy());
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
  EXPECT_EQ(loop.rt.rejected(ex::Reject::not_owner), 0u);
}
