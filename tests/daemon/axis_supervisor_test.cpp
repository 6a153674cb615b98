// The supervisor's per-axis phase machine on a fake clock, with recorded actions: no bus, no threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "daemon/hdtorqued/axis_supervisor.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

using Phase = AxisSupervisor::Phase;
using Event = canopen::HeartbeatConsumer::Event;
using Inputs = AxisSupervisor::Inputs;

constexpr std::int64_t ms(std::int64_t v) { return v * 1'000'000; }

struct Fault {
  std::int64_t t;
  std::string source;
  std::uint16_t code;
  std::string text;
  bool operator==(const Fault& o) const {
    return t == o.t && source == o.source && code == o.code && text == o.text;
  }
};
std::ostream& operator<<(std::ostream& os, const Fault& f) {
  return os << "{t=" << f.t << " " << f.source << " 0x" << std::hex << f.code << std::dec << " '" << f.text << "'}";
}

const char* request_name(AxisRequest r) {
  switch (r) {
    case AxisRequest::off: return "off";
    case AxisRequest::enable: return "enable";
    case AxisRequest::run: return "run";
    case AxisRequest::ramp_down: return "ramp_down";
    case AxisRequest::disable: return "disable";
    case AxisRequest::fault_reset: return "fault_reset";
  }
  return "?";
}

// The fake clock and the recording actions. A start-up takes the scripted time (the clock moves on
// by it), as does the 0x603F read; hooks run "during" them, like frames dispatched meanwhile.
struct Recorder final : AxisSupervisor::Actions {
  std::int64_t now = 0;
  struct Boot {
    bool ok;
    std::int64_t duration;
  };
  std::deque<Boot> boots;  // scripted start-ups; when empty: ok, instantly
  std::int64_t read_duration = 0;
  std::function<void()> during_boot, during_read;
  int boot_calls = 0, reads = 0;
  std::vector<std::string> requests;  // "t_ms request"
  std::vector<Fault> faults;
  std::vector<std::string> lines;     // "level: text"
  AxisRequest last = AxisRequest::off;

  AxisSupervisor::BootResult boot_non_rt() override {
    ++boot_calls;
    Boot b{true, 0};
    if (!boots.empty()) {
      b = boots.front();
      boots.pop_front();
    }
    if (during_boot) during_boot();
    now += b.duration;
    return {b.ok, now};
  }
  // What the 0x603F read gives: by default a communication error (0x8110 CAN overrun), one of the
  // classes reset automatically by default.
  bool read_ok = true;
  std::uint16_t read_code = 0x8110;
  std::vector<std::int64_t> pre_ops;  // times of NMT enter pre-operational
  AxisSupervisor::ErrorCodeResult read_error_code_non_rt() override {
    ++reads;
    if (during_read) during_read();
    now += read_duration;
    return {now, read_ok, read_code};
  }
  std::vector<AxisRequest> pre_op_requests;  // the request in force at each of them
  void enter_pre_operational_non_rt() override {
    pre_ops.push_back(now);
    pre_op_requests.push_back(last);
  }
  void set_request(AxisRequest r) override {
    last = r;
    requests.push_back(std::to_string(now / ms(1)) + " " + request_name(r));
  }
  void record_fault(const std::string& source, std::uint16_t code, const std::string& text) override {
    faults.push_back({now, source, code, text});
  }
  void log(AxisSupervisor::LogLevel level, const std::string& line) override {
    const char* l = level == AxisSupervisor::LogLevel::info ? "info" : level == AxisSupervisor::LogLevel::warn ? "warn" : "error";
    lines.push_back(std::string(l) + ": " + line);
  }
};

AxisSupervisor::Config test_config() {
  AxisSupervisor::Config c;
  c.axis_name = "a1";
  c.node_id = 5;
  c.faults.on_fault = FaultAction::reset;
  c.faults.max_resets = 3;
  c.faults.fault_window_s = 60.0;
  c.faults.reset_delay_ms = 500;
  c.faults.on_heartbeat_loss = FaultAction::reset;
  c.enable_timeout_ms = 2000;
  c.heartbeat_timeout_ms = 350;
  return c;
}

// What the loop reports.
Inputs no_tpdo() { return {0x0000, false, true, false}; }
Inputs switching_on() { return {0x0233, true, false, false}; }   // switched on, fresh
Inputs controlling() { return {0x0237, true, false, true}; }     // operation enabled, law active
Inputs drive_fault() { return {0x0218, true, false, false}; }    // fault bit, fresh
Inputs stale_fault() { return {0x0218, true, true, false}; }     // fault bit, but the sample is stale
Inputs tpdos_missing() { return {0x0237, true, true, false}; }   // stale, law not active

struct Fixture {
  Recorder rec;
  AxisSupervisor sup;
  explicit Fixture(AxisSupervisor::Config c = test_config()) : sup(std::move(c), rec) {}
  void step(std::int64_t t, const Inputs& in) {
    rec.now = t;
    sup.step_non_rt(t, in);
  }
  void event(std::int64_t t, Event ev) {
    rec.now = t;
    sup.on_heartbeat_event_non_rt(t, ev);
  }
  // Start-up at t (instant), then the loop controls at t + 10 ms: running since t + 10 ms.
  void to_running(std::int64_t t) {
    step(t, no_tpdo());
    ASSERT_EQ(sup.state().phase, Phase::enabling);
    step(t + ms(10), controlling());
    ASSERT_EQ(sup.state().phase, Phase::running);
  }
  // A drive fault seen in running at t, then (when it resets) the reset and the re-enable through
  // to running again. Returns the phase right after the fault was acted on.
  Phase fault_and_recover(std::int64_t t) {
    step(t, drive_fault());
    const Phase p = sup.state().phase;
    if (p != Phase::fault_wait) return p;
    const std::int64_t since = sup.state().phase_since;
    step(since + ms(500), drive_fault());
    step(since + ms(601), switching_on());
    step(since + ms(700), controlling());
    return p;
  }
};

// ---- start-up ---------------------------------------------------------------------------------

TEST(AxisSupervisor, failed_boot_is_retried_every_second_and_never_requests_run) {
  Fixture f;
  f.rec.boots = {{false, ms(300)}, {false, ms(300)}, {true, ms(200)}};
  f.step(ms(1000), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 1);
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.sup.state().next_try, ms(2300));  // 1 s after the failed attempt ended
  f.step(ms(1500), no_tpdo());
  f.step(ms(2299), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 1);
  f.step(ms(2300), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);
  EXPECT_EQ(f.sup.state().next_try, ms(3600));
  f.step(ms(3599), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_FALSE(f.sup.state().booted_once);
  EXPECT_EQ(f.rec.requests, (std::vector<std::string>{"1000 off", "2300 off"}));
  f.step(ms(3600), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 3);
  EXPECT_EQ(f.rec.requests, (std::vector<std::string>{"1000 off", "2300 off", "3600 off", "3800 run"}));
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.sup.state().phase_since, ms(3800));
  EXPECT_TRUE(f.sup.state().booted_once);
  // The supervisor logs only the phase change; the start-up's failures are the sequence's to log.
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{"info: axis a1 (node 5): booting -> enabling"}));
  EXPECT_TRUE(f.rec.faults.empty());
}

TEST(AxisSupervisor, enable_timeout_requests_off_and_retries_boot_after_one_second) {
  Fixture f;
  f.rec.boots = {{true, ms(1500)}};  // enabling counts from the end of the start-up: 2500 ms
  f.step(ms(1000), no_tpdo());
  EXPECT_EQ(f.sup.state().phase_since, ms(2500));
  f.step(ms(4500), no_tpdo());  // 2000 ms: not yet beyond the timeout
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_TRUE(f.rec.faults.empty());
  f.step(ms(4501), no_tpdo());
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.sup.state().next_try, ms(5501));
  EXPECT_EQ(f.rec.faults, (std::vector<Fault>{{ms(4501), "enable-timeout", 0, "enable timeout"}}));
  EXPECT_EQ(f.rec.requests, (std::vector<std::string>{"1000 off", "2500 run", "4501 off"}));
  ASSERT_EQ(f.rec.lines.size(), 3u);
  EXPECT_EQ(f.rec.lines[1],
            "error: axis a1 (node 5): not operation enabled within 2000 ms (statusword 0x0000, not ready "
            "to switch on, no TPDO received)");
  EXPECT_EQ(f.rec.lines[2], "info: axis a1 (node 5): enabling -> booting");
  f.step(ms(5500), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 1);
  f.step(ms(5501), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
}

TEST(AxisSupervisor, enable_timeout_line_shows_the_drive_state_when_tpdos_arrive) {
  Fixture f;
  f.step(ms(1000), no_tpdo());
  f.step(ms(3001), switching_on());
  ASSERT_EQ(f.rec.lines.size(), 3u);
  EXPECT_EQ(f.rec.lines[1],
            "error: axis a1 (node 5): not operation enabled within 2000 ms (statusword 0x0233, switched on)");
}

// ---- drive faults -----------------------------------------------------------------------------

TEST(AxisSupervisor, a_fault_during_the_first_50_ms_of_enabling_is_not_acted_on) {
  Fixture f;
  f.step(ms(1000), no_tpdo());  // enabling since 1000
  f.step(ms(1010), drive_fault());
  f.step(ms(1050), drive_fault());
  f.step(ms(1051), stale_fault());  // a stale statusword's fault bit is never acted on
  EXPECT_EQ(f.rec.reads, 0);
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.last, AxisRequest::run);
  f.step(ms(1051), drive_fault());
  EXPECT_EQ(f.rec.reads, 1);
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
}

TEST(AxisSupervisor, fault_is_reset_after_reset_delay_up_to_max_resets_in_the_window_then_held) {
  Fixture f;
  f.rec.read_duration = ms(20);  // the 0x603F read: times after it count from its end
  f.to_running(ms(1000));
  // First fault at 2000: read until 2020, zero torque, reset pending.
  f.step(ms(2000), drive_fault());
  EXPECT_EQ(f.rec.reads, 1);
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  EXPECT_EQ(f.sup.state().phase_since, ms(2020));
  EXPECT_EQ(f.sup.state().resets, (std::deque<std::int64_t>{ms(2020)}));
  f.step(ms(2519), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  f.step(ms(2520), drive_fault());  // reset_delay_ms = 500 after the read
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);
  // The drive is still in Fault 100 ms after the reset (past the 50 ms debounce): a new fault.
  f.step(ms(2620), drive_fault());
  EXPECT_EQ(f.rec.reads, 2);
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  // Resets 2 and 3 (the drive clears its fault this time).
  EXPECT_EQ(f.sup.state().resets, (std::deque<std::int64_t>{ms(2020), ms(2640)}));
  f.step(ms(3140), switching_on());
  EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);
  f.step(ms(3240), switching_on());
  EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);  // 100 ms: not yet
  f.step(ms(3241), switching_on());
  EXPECT_EQ(f.rec.last, AxisRequest::run);
  f.step(ms(3300), controlling());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  EXPECT_EQ(f.fault_and_recover(ms(5000)), Phase::fault_wait);
  EXPECT_EQ(f.sup.state().resets.size(), 3u);
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  // The fourth fault within 60 s: held at zero torque.
  f.rec.lines.clear();
  f.step(ms(8000), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_held);
  EXPECT_EQ(f.sup.phase_from_any(), Phase::fault_held);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
  EXPECT_EQ(f.sup.state().resets.size(), 3u);
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{
                             "error: axis a1 (node 5): fault held at zero torque (too many resets in the "
                             "window); `hdtorquectl fault reset` to retry",
                             "info: axis a1 (node 5): running -> fault (held at zero torque)"}));
  const std::size_t n = f.rec.requests.size();
  f.step(ms(100000), switching_on());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_held);
  EXPECT_EQ(f.rec.requests.size(), n);
  // A manual reset forgets the window.
  f.sup.request_manual_reset();
  f.step(ms(100010), switching_on());
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);
  EXPECT_TRUE(f.sup.state().resets.empty());
}

TEST(AxisSupervisor, resets_older_than_the_fault_window_no_longer_count) {
  auto cfg = test_config();
  cfg.faults.max_resets = 2;
  cfg.faults.fault_window_s = 10.0;
  // Two resets (at 2000 and 5000), a third fault exactly 10 s after the first reset: still counted.
  {
    Fixture f(cfg);
    f.to_running(ms(1000));
    EXPECT_EQ(f.fault_and_recover(ms(2000)), Phase::fault_wait);
    EXPECT_EQ(f.fault_and_recover(ms(5000)), Phase::fault_wait);
    EXPECT_EQ(f.fault_and_recover(ms(12000)), Phase::fault_held);
  }
  // 1 ns later the first has left the window: reset again, and the window holds the last two.
  {
    Fixture f(cfg);
    f.to_running(ms(1000));
    EXPECT_EQ(f.fault_and_recover(ms(2000)), Phase::fault_wait);
    EXPECT_EQ(f.fault_and_recover(ms(5000)), Phase::fault_wait);
    EXPECT_EQ(f.fault_and_recover(ms(12000) + 1), Phase::fault_wait);
    EXPECT_EQ(f.sup.state().resets, (std::deque<std::int64_t>{ms(5000), ms(12000) + 1}));
    EXPECT_EQ(f.fault_and_recover(ms(14000)), Phase::fault_held);  // 5000 and 12000 still in
  }
}

TEST(AxisSupervisor, on_fault_stop_holds_at_zero_torque_until_a_manual_reset) {
  auto cfg = test_config();
  cfg.faults.on_fault = FaultAction::stop;
  Fixture f(cfg);
  f.to_running(ms(1000));
  f.rec.lines.clear();
  f.step(ms(2000), drive_fault());
  EXPECT_EQ(f.rec.reads, 1);
  EXPECT_EQ(f.sup.state().phase, Phase::fault_held);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
  EXPECT_TRUE(f.sup.state().resets.empty());
  EXPECT_EQ(f.rec.lines.front(),
            "error: axis a1 (node 5): fault held at zero torque (fault_policy.on_fault = stop); "
            "`hdtorquectl fault reset` to retry");
  for (std::int64_t t = 2100; t < 20000; t += 700) f.step(ms(t), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_held);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
  EXPECT_EQ(f.rec.reads, 1);
  f.sup.request_manual_reset();
  f.step(ms(20000), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);
  f.step(ms(20101), switching_on());
  EXPECT_EQ(f.rec.last, AxisRequest::run);
  f.step(ms(20200), controlling());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
}

TEST(AxisSupervisor, a_step_late_past_the_enable_timeout_after_a_fault_reset_requests_off_never_run) {
  // The supervisor loop can be blocked for seconds by another axis' start-up: the first step after
  // the fault reset is then beyond both the 100 ms hold and the enable timeout.
  Fixture f;
  f.to_running(ms(1000));
  f.step(ms(2000), drive_fault());
  f.step(ms(2500), drive_fault());
  ASSERT_EQ(f.rec.last, AxisRequest::fault_reset);
  const std::size_t n = f.rec.requests.size();
  f.step(ms(4501), switching_on());
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(std::vector<std::string>(f.rec.requests.begin() + static_cast<std::ptrdiff_t>(n), f.rec.requests.end()),
            (std::vector<std::string>{"4501 off"}));
}

TEST(AxisSupervisor, manual_reset_outside_a_fault_is_dropped) {
  Fixture f;
  f.to_running(ms(1000));
  f.sup.request_manual_reset();
  f.step(ms(2000), controlling());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  // Taken and dropped: the next fault still goes through the automatic reset.
  f.step(ms(3000), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  f.step(ms(3010), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
}

// ---- TPDOs missing ----------------------------------------------------------------------------

TEST(AxisSupervisor, tpdos_missing_while_running_is_recorded_once_and_goes_back_to_enabling) {
  Fixture f;
  f.to_running(ms(1000));  // running since 1010
  const std::size_t nreq = f.rec.requests.size();
  f.step(ms(1060), tpdos_missing());
  f.step(ms(1110), tpdos_missing());  // 100 ms in running: not yet
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  f.rec.lines.clear();
  f.step(ms(1111), tpdos_missing());
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.faults, (std::vector<Fault>{{ms(1111), "tpdo-timeout", 0, "TPDOs missing"}}));
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{"warn: axis a1 (node 5): TPDOs missing, torque at zero",
                                                   "info: axis a1 (node 5): running -> enabling"}));
  // The request stays run (the loop holds zero torque on stale samples; control resumes by itself).
  EXPECT_EQ(f.rec.requests.size(), nreq);
  for (std::int64_t t = 1200; t <= 3000; t += 100) f.step(ms(t), tpdos_missing());
  EXPECT_EQ(f.rec.faults.size(), 1u);
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  f.step(ms(3050), controlling());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  // A new gap later is a new record.
  f.step(ms(9000), tpdos_missing());
  EXPECT_EQ(f.rec.faults.size(), 2u);
  // Not controlling with fresh samples (switching) is not a TPDO gap.
  f.step(ms(9100), controlling());
  f.step(ms(12000), switching_on());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  EXPECT_EQ(f.rec.faults.size(), 2u);
}

// ---- heartbeat --------------------------------------------------------------------------------

TEST(AxisSupervisor, heartbeat_loss_requests_off_then_a_boot_up_reboots_and_reconfigures_with_resume) {
  auto cfg = test_config();
  cfg.faults.on_heartbeat_return = FaultPolicyConfig::OnReturn::resume;
  Fixture f(cfg);
  f.to_running(ms(1000));
  f.rec.lines.clear();
  f.event(ms(2000), Event::timed_out);
  EXPECT_EQ(f.sup.state().phase, Phase::lost);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  EXPECT_EQ(f.sup.heartbeat_losses_from_any(), 1u);
  EXPECT_EQ(f.rec.faults, (std::vector<Fault>{{ms(2000), "heartbeat", 0x8130, "heartbeat lost"}}));
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{
                             "error: axis a1 (node 5): heartbeat lost (none for 350 ms): zero torque",
                             "info: axis a1 (node 5): running -> heartbeat lost (waiting for boot-up)"}));
  // While lost: no start-up, a second timeout is not counted.
  for (std::int64_t t = 2100; t < 6000; t += 500) f.step(ms(t), no_tpdo());
  EXPECT_EQ(f.rec.pre_ops, (std::vector<std::int64_t>{ms(2100)}));  // the loop's RPDOs stopped
  f.event(ms(6000), Event::timed_out);
  EXPECT_EQ(f.rec.boot_calls, 1);
  EXPECT_EQ(f.sup.heartbeat_losses_from_any(), 1u);
  EXPECT_EQ(f.rec.faults.size(), 1u);
  // The drive boots: re-configure at once.
  f.rec.lines.clear();
  f.event(ms(7000), Event::rebooted);
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.sup.state().next_try, 0);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  EXPECT_EQ(f.sup.reboots_from_any(), 1u);
  EXPECT_EQ(f.rec.faults.back(), (Fault{ms(7000), "reboot", 0, "unexpected boot-up"}));
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{
                             "error: axis a1 (node 5): drive rebooted (unexpected boot-up): zero torque",
                             "info: axis a1 (node 5): heartbeat lost (waiting for boot-up) -> booting"}));
  f.step(ms(7001), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
  EXPECT_EQ(f.rec.last, AxisRequest::run);
}

TEST(AxisSupervisor, a_reboot_while_running_requests_off_and_reconfigures_with_resume) {
  auto cfg = test_config();
  cfg.faults.on_heartbeat_return = FaultPolicyConfig::OnReturn::resume;
  Fixture f(cfg);
  f.to_running(ms(1000));
  f.event(ms(2000), Event::rebooted);
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  // A boot-up outside boot counts as a reboot even when flagged as expected.
  Fixture g(cfg);
  g.to_running(ms(1000));
  g.event(ms(2000), Event::boot_up);
  EXPECT_EQ(g.sup.state().phase, Phase::boot);
  EXPECT_EQ(g.rec.last, AxisRequest::off);
  EXPECT_EQ(g.sup.reboots_from_any(), 1u);
}

TEST(AxisSupervisor, heartbeat_back_without_boot_up_with_resume_reconfigures_the_pre_operational_node) {
  auto cfg = test_config();
  cfg.faults.on_heartbeat_return = FaultPolicyConfig::OnReturn::resume;
  Fixture f(cfg);
  f.to_running(ms(1000));
  f.event(ms(2000), Event::timed_out);
  f.step(ms(2010), no_tpdo());  // the loop's off sequence is over: pre-operational
  EXPECT_EQ(f.rec.pre_ops.size(), 1u);
  f.rec.lines.clear();
  f.event(ms(2500), Event::recovered);
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{
                             "warn: axis a1 (node 5): heartbeat back",
                             "info: axis a1 (node 5): heartbeat lost (waiting for boot-up) -> booting"}));
  f.step(ms(2510), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);  // the start-up starts the node again (NMT start)
  f.step(ms(2600), controlling());
  EXPECT_EQ(f.sup.state().phase, Phase::running);
  EXPECT_EQ(f.rec.faults.size(), 1u);  // only the loss
}

TEST(AxisSupervisor, heartbeat_or_drive_back_after_a_loss_waits_for_a_manual_reset_by_default) {
  // The heartbeat comes back without a boot-up, a boot-up after a loss, a reboot while running:
  // zero torque (off) until `fault reset`, which re-configures.
  for (const Event back : {Event::recovered, Event::rebooted, Event::boot_up}) {
    Fixture f;
    f.to_running(ms(1000));
    if (back != Event::boot_up) f.event(ms(2000), Event::timed_out);
    f.rec.lines.clear();
    f.event(ms(2500), back);
    const std::size_t nreq = f.rec.requests.size();
    EXPECT_EQ(f.sup.state().phase, Phase::wait_reset) << static_cast<int>(back);
    EXPECT_EQ(f.rec.last, AxisRequest::off);
    ASSERT_FALSE(f.rec.lines.empty());
    EXPECT_EQ(f.rec.lines.back(),
              "info: axis a1 (node 5): " +
                  std::string(back == Event::boot_up ? "running" : "heartbeat lost (waiting for boot-up)") +
                  " -> heartbeat back (waiting for fault reset)");
    for (std::int64_t t = 2600; t < 12000; t += 100)
      f.step(ms(t), back == Event::recovered ? switching_on() : no_tpdo());
    f.event(ms(12000), Event::rebooted);  // another boot-up changes nothing
    EXPECT_EQ(f.sup.state().phase, Phase::wait_reset);
    EXPECT_EQ(f.rec.boot_calls, 1);
    for (std::size_t r = nreq; r < f.rec.requests.size(); ++r) EXPECT_EQ(f.rec.requests[r].substr(f.rec.requests[r].find(' ')), " off");
    f.sup.request_manual_reset();
    f.step(ms(12100), no_tpdo());
    EXPECT_EQ(f.sup.state().phase, Phase::boot);
    f.step(ms(12110), no_tpdo());
    EXPECT_EQ(f.rec.boot_calls, 2);
    EXPECT_EQ(f.sup.state().phase, Phase::enabling);
    EXPECT_EQ(f.rec.last, AxisRequest::run);
  }
}

TEST(AxisSupervisor, off_puts_the_node_pre_operational_once_the_loop_ended_its_off_sequence) {
  Fixture f;
  f.to_running(ms(1000));
  Inputs sending = tpdos_missing();
  sending.rpdos_active = true;  // the loop still sends its zero-torque + quick-stop RPDOs
  f.event(ms(2000), Event::timed_out);
  f.step(ms(2010), sending);
  f.step(ms(2020), sending);
  EXPECT_TRUE(f.rec.pre_ops.empty());
  f.step(ms(2030), no_tpdo());  // RPDOs stopped
  EXPECT_EQ(f.rec.pre_ops, (std::vector<std::int64_t>{ms(2030)}));
  EXPECT_EQ(f.rec.pre_op_requests, (std::vector<AxisRequest>{AxisRequest::off}));
  EXPECT_NE(std::find(f.rec.lines.begin(), f.rec.lines.end(),
                      "info: axis a1 (node 5): zero torque and stop sent, RPDOs stopped: NMT enter pre-operational"),
            f.rec.lines.end());
  f.step(ms(2040), no_tpdo());
  EXPECT_EQ(f.rec.pre_ops.size(), 1u);  // once

  // A reboot -> boot at once (on_heartbeat_return = resume): the start-up waits for the off
  // sequence and the pre-operational.
  auto resume = test_config();
  resume.faults.on_heartbeat_return = FaultPolicyConfig::OnReturn::resume;
  Fixture g(resume);
  g.to_running(ms(1000));
  g.event(ms(2000), Event::rebooted);
  ASSERT_EQ(g.sup.state().phase, Phase::boot);
  for (std::int64_t t = 2010; t < 2900; t += 100) g.step(ms(t), sending);
  EXPECT_EQ(g.rec.boot_calls, 1) << "start-up during the off sequence";
  EXPECT_TRUE(g.rec.pre_ops.empty());
  g.step(ms(2950), no_tpdo());
  EXPECT_EQ(g.rec.pre_ops, (std::vector<std::int64_t>{ms(2950)}));
  EXPECT_EQ(g.rec.boot_calls, 2);

  // A loop that never ends it (stalled): pre-operational after kOffSequenceTimeoutNs anyway.
  Fixture h;
  h.to_running(ms(1000));
  h.event(ms(2000), Event::timed_out);
  h.step(ms(2999), sending);
  EXPECT_TRUE(h.rec.pre_ops.empty());
  h.step(ms(3001), sending);
  EXPECT_EQ(h.rec.pre_ops, (std::vector<std::int64_t>{ms(3001)}));
  EXPECT_EQ(h.rec.lines.back(), "warn: axis a1 (node 5): the loop's off sequence did not end within 1000 ms: NMT "
                                "enter pre-operational");
  // Off from off (start-up attempts) puts nothing pre-operational.
  Fixture k;
  k.rec.boots = {{false, ms(10)}, {false, ms(10)}};
  k.step(ms(1000), no_tpdo());
  k.step(ms(2100), no_tpdo());
  EXPECT_TRUE(k.rec.pre_ops.empty());
}

TEST(AxisSupervisor, only_fault_codes_of_the_auto_reset_classes_are_reset_automatically) {
  struct Case {
    std::uint16_t code;
    bool reset;
  };
  // Default: communication 0x81xx, protocol 0x82xx, synchronisation 0x87xx.
  const Case cases[] = {{0x8110, true},  {0x8130, true},  {0x8250, true},  {0x8700, true},
                        {0x2310, false}, {0x2320, false}, {0x3220, false}, {0x4210, false},
                        {0x5530, false}, {0x6010, false}, {0x7305, false}, {0x8611, false},
                        {0x8400, false}, {0xFF01, false}, {0x0000, false}, {0x1000, false}};
  for (const Case& c : cases) {
    Fixture f;
    f.rec.read_code = c.code;
    f.to_running(ms(1000));
    f.step(ms(2000), drive_fault());
    EXPECT_EQ(f.sup.state().phase, c.reset ? Phase::fault_wait : Phase::fault_held) << std::hex << c.code;
    EXPECT_EQ(f.rec.last, AxisRequest::enable);
    if (!c.reset) {
      char line[160];
      std::snprintf(line, sizeof line,
                    "error: axis a1 (node 5): fault held at zero torque (error code 0x%04X not in "
                    "fault_policy.auto_reset_codes); `hdtorquectl fault reset` to retry",
                    static_cast<unsigned>(c.code));
      ASSERT_GE(f.rec.lines.size(), 2u);
      EXPECT_EQ(f.rec.lines[f.rec.lines.size() - 2], line);
      for (std::int64_t t = 2100; t < 5000; t += 100) f.step(ms(t), drive_fault());
      EXPECT_EQ(f.sup.state().phase, Phase::fault_held);
      EXPECT_EQ(f.rec.last, AxisRequest::enable);
      f.sup.request_manual_reset();
      f.step(ms(5000), drive_fault());
      EXPECT_EQ(f.rec.last, AxisRequest::fault_reset);
    }
  }
  // Unreadable 0x603F: held.
  Fixture u;
  u.rec.read_ok = false;
  u.to_running(ms(1000));
  u.step(ms(2000), drive_fault());
  EXPECT_EQ(u.sup.state().phase, Phase::fault_held);
  // Configured classes: over-current 0x23xx and one exact code.
  auto cfg = test_config();
  cfg.faults.auto_reset_codes = {{0x2300, 0xFF00}, {0x7305, 0xFFFF}};
  for (const Case& c : {Case{0x2310, true}, Case{0x7305, true}, Case{0x7306, false}, Case{0x8110, false}}) {
    Fixture f(cfg);
    f.rec.read_code = c.code;
    f.to_running(ms(1000));
    f.step(ms(2000), drive_fault());
    EXPECT_EQ(f.sup.state().phase, c.reset ? Phase::fault_wait : Phase::fault_held) << std::hex << c.code;
  }
}

TEST(AxisSupervisor, heartbeat_events_during_start_up_are_left_to_the_start_up_sequence) {
  Fixture f;
  f.rec.boots = {{false, ms(100)}};
  f.step(ms(1000), no_tpdo());
  f.event(ms(1200), Event::timed_out);
  f.event(ms(1300), Event::boot_up);     // the expected one
  f.event(ms(1400), Event::recovered);  // logged only
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.sup.state().next_try, ms(2100));
  EXPECT_EQ(f.sup.heartbeat_losses_from_any(), 0u);
  EXPECT_EQ(f.sup.reboots_from_any(), 0u);
  EXPECT_TRUE(f.rec.faults.empty());
  EXPECT_EQ(f.rec.lines, (std::vector<std::string>{"warn: axis a1 (node 5): heartbeat back"}));
}

TEST(AxisSupervisor, heartbeat_loss_with_on_heartbeat_loss_stop_stays_stopped_until_a_manual_reset) {
  auto cfg = test_config();
  cfg.faults.on_heartbeat_loss = FaultAction::stop;
  Fixture f(cfg);
  f.to_running(ms(1000));
  f.event(ms(2000), Event::timed_out);
  EXPECT_EQ(f.sup.state().phase, Phase::stopped);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  f.event(ms(3000), Event::rebooted);   // recorded, but the axis stays stopped
  f.event(ms(3500), Event::recovered);
  f.event(ms(3600), Event::timed_out);
  for (std::int64_t t = 4000; t < 9000; t += 1000) f.step(ms(t), no_tpdo());
  EXPECT_EQ(f.sup.state().phase, Phase::stopped);
  EXPECT_EQ(f.rec.last, AxisRequest::off);
  EXPECT_EQ(f.rec.boot_calls, 1);
  EXPECT_EQ(f.sup.reboots_from_any(), 1u);
  EXPECT_EQ(f.sup.heartbeat_losses_from_any(), 1u);
  f.sup.request_manual_reset();
  f.step(ms(9000), no_tpdo());
  EXPECT_EQ(f.sup.state().phase, Phase::boot);
  EXPECT_EQ(f.rec.boot_calls, 1);  // the start-up runs on the next step
  f.step(ms(9010), no_tpdo());
  EXPECT_EQ(f.rec.boot_calls, 2);
  EXPECT_EQ(f.sup.state().phase, Phase::enabling);
}

TEST(AxisSupervisor, events_dispatched_during_the_0x603F_read_leave_the_axis_at_zero_torque) {
  // The read dispatches frames: a reboot seen meanwhile, then the fault handling itself.
  Fixture f;
  f.to_running(ms(1000));
  f.rec.during_read = [&] { f.sup.on_heartbeat_event_non_rt(f.rec.now, Event::rebooted); };
  f.step(ms(2000), drive_fault());
  EXPECT_EQ(f.sup.state().phase, Phase::fault_wait);
  EXPECT_EQ(f.rec.last, AxisRequest::enable);
  EXPECT_EQ(f.sup.reboots_from_any(), 1u);
}

// ---- invariants -------------------------------------------------------------------------------

// Whatever happens, an axis outside enabling/running has a zero-torque request (off, or enable in
// the fault phases), every transition out of running/enabling sets one, and run is never requested
// into any other phase. Random inputs (controlling only while run is requested, as the loop does),
// events (also during the blocking actions), boot outcomes and manual resets, under every policy.
TEST(AxisSupervisor, the_request_gives_zero_torque_in_every_phase_but_enabling_and_running) {
  using OnReturn = FaultPolicyConfig::OnReturn;
  for (const FaultAction on_fault : {FaultAction::reset, FaultAction::stop})
    for (const FaultAction on_loss : {FaultAction::reset, FaultAction::stop})
    for (const OnReturn on_return : {OnReturn::wait, OnReturn::resume}) {
      auto cfg = test_config();
      cfg.faults.on_fault = on_fault;
      cfg.faults.on_heartbeat_loss = on_loss;
      cfg.faults.on_heartbeat_return = on_return;
      cfg.faults.fault_window_s = 5.0;
      Fixture f(cfg);
      std::mt19937 rng(1234u + static_cast<unsigned>(on_fault) * 2u + static_cast<unsigned>(on_loss));
      auto pick = [&](int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng); };
      const Event events[] = {Event::timed_out, Event::rebooted, Event::boot_up, Event::recovered,
                              Event::state_changed};
      const Inputs inputs[] = {no_tpdo(), switching_on(), controlling(), drive_fault(), stale_fault(),
                               tpdos_missing()};
      auto random_event = [&] { f.sup.on_heartbeat_event_non_rt(f.rec.now, events[pick(5)]); };
      f.rec.during_boot = [&] { if (pick(8) == 0) random_event(); };
      f.rec.during_read = [&] { if (pick(4) == 0) random_event(); };
      std::int64_t t = ms(1000);
      int seen[9] = {};  // one per phase
      for (int k = 0; k < 20000; ++k) {
        t += ms(pick(4) == 0 ? pick(1500) : pick(60));
        if (f.rec.boots.empty()) f.rec.boots.push_back({pick(3) != 0, ms(pick(300))});
        f.rec.read_duration = ms(pick(50));
        f.rec.read_ok = pick(8) != 0;
        f.rec.read_code = pick(2) == 0 ? std::uint16_t{0x8250} : std::uint16_t{0x2310};
        const Phase before = f.sup.state().phase;
        const std::size_t nreq = f.rec.requests.size();
        const int what = pick(20);
        if (what == 0) f.sup.request_manual_reset();
        if (what <= 2) f.event(t, events[pick(5)]);
        else {
          Inputs in = inputs[pick(6)];
          in.rpdos_active = pick(3) == 0;
          // The loop runs the law only when asked to run.
          if (in.controlling && f.rec.last != AxisRequest::run) in = switching_on();
          f.step(t, in);
        }
        t = std::max(t, f.rec.now);
        const auto& s = f.sup.state();
        const Phase p = s.phase;
        ++seen[static_cast<int>(p)];
        ASSERT_EQ(s.request, f.rec.last);
        ASSERT_EQ(f.sup.phase_from_any(), p);
        switch (p) {
          case Phase::boot:
          case Phase::lost:
          case Phase::stopped:
          case Phase::wait_reset:
          case Phase::sensor_fault:
            ASSERT_EQ(s.request, AxisRequest::off) << "phase " << AxisSupervisor::phase_name(p) << " at step " << k;
            break;
          case Phase::fault_wait:
          case Phase::fault_held:
            ASSERT_EQ(s.request, AxisRequest::enable) << "phase " << AxisSupervisor::phase_name(p) << " at step " << k;
            break;
          case Phase::enabling:
            ASSERT_TRUE(s.request == AxisRequest::run || s.request == AxisRequest::fault_reset) << k;
            break;
          case Phase::running:
            ASSERT_EQ(s.request, AxisRequest::run) << k;
            break;
        }
        const bool was_active = before == Phase::running || before == Phase::enabling;
        const bool is_active = p == Phase::running || p == Phase::enabling;
        if (was_active && !is_active) {
          ASSERT_GT(f.rec.requests.size(), nreq) << "left " << AxisSupervisor::phase_name(before)
                                                 << " without a new request, step " << k;
        }
        if (!is_active) {
          for (std::size_t r = nreq; r < f.rec.requests.size(); ++r) {
            ASSERT_EQ(f.rec.requests[r].find(" run"), std::string::npos) << f.rec.requests[r] << ", step " << k;
          }
        }
      }
      // The node is put pre-operational only while the axis is off (never under a run request).
      for (const AxisRequest r : f.rec.pre_op_requests) ASSERT_EQ(r, AxisRequest::off);
      EXPECT_GT(f.rec.pre_ops.size(), 0u);
      if (on_return == OnReturn::wait) {
        EXPECT_GT(seen[static_cast<int>(Phase::wait_reset)], 0);
      }
      // The walk went through every phase the policy allows.
      EXPECT_GT(seen[static_cast<int>(Phase::running)], 0);
      EXPECT_GT(seen[static_cast<int>(Phase::fault_held)], 0);
      EXPECT_GT(seen[static_cast<int>(on_loss == FaultAction::stop ? Phase::stopped : Phase::lost)], 0);
      if (on_fault == FaultAction::reset) {
        EXPECT_GT(seen[static_cast<int>(Phase::fault_wait)], 0);
      }
    }
}

// ---- names and configuration ------------------------------------------------------------------

TEST(AxisSupervisor, phase_names_are_the_texts_of_hdtorquectl_status) {
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::boot), "booting");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::enabling), "enabling");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::running), "running");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::fault_wait), "fault (reset pending)");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::fault_held), "fault (held at zero torque)");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::lost), "heartbeat lost (waiting for boot-up)");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::stopped), "stopped");
  EXPECT_STREQ(AxisSupervisor::phase_name(Phase::wait_reset), "heartbeat back (waiting for fault reset)");
}

TEST(AxisSupervisor, config_and_inputs_come_from_the_daemon_config_and_the_shared_axis_state) {
  DaemonConfig dc;
  dc.axes.resize(2);
  dc.axes[1].name = "wrist";
  dc.axes[1].node_id = 9;
  dc.faults.on_fault = FaultAction::stop;
  dc.faults.max_resets = 7;
  dc.faults.fault_window_s = 12.5;
  dc.faults.reset_delay_ms = 250;
  dc.faults.on_heartbeat_loss = FaultAction::stop;
  dc.canopen.enable_timeout_ms = 1234;
  dc.canopen.heartbeat_timeout_ms = 420;
  const auto c = AxisSupervisor::config_for(dc, 1);
  EXPECT_EQ(c.axis_name, "wrist");
  EXPECT_EQ(c.node_id, 9);
  EXPECT_EQ(c.faults.on_fault, FaultAction::stop);
  EXPECT_EQ(c.faults.max_resets, 7u);
  EXPECT_DOUBLE_EQ(c.faults.fault_window_s, 12.5);
  EXPECT_EQ(c.faults.reset_delay_ms, 250u);
  EXPECT_EQ(c.faults.on_heartbeat_loss, FaultAction::stop);
  EXPECT_EQ(c.enable_timeout_ms, 1234u);
  EXPECT_EQ(c.heartbeat_timeout_ms, 420u);

  AxisShared sh;
  sh.statusword = 0x0218;
  sh.tpdo_seen = true;
  sh.stale = false;
  sh.controlling = true;
  const auto in = Inputs::from(sh);
  EXPECT_EQ(in.statusword, 0x0218);
  EXPECT_TRUE(in.tpdo_seen);
  EXPECT_FALSE(in.stale);
  EXPECT_TRUE(in.controlling);
}

}  // namespace
