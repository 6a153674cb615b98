// shutdown_axes_non_rt on a virtual clock with scripted drives and a scripted non-RT socket: the
// order of the requests, the RT loop stopped before NMT, and what happens when an NMT enter
// pre-operational frame cannot be sent.
#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "daemon/hdtorqued/shutdown.h"
#include "drivers/cia402/cia402.h"

using namespace hdtorque;
using namespace hdtorque::daemon;

namespace {

constexpr std::uint16_t kSwOperationEnabled = 0x0227;
constexpr std::uint16_t kSwReadyToSwitchOn = 0x0221;

// The RT side as the shutdown sees it: on every sleep one cycle passes; an axis asked to ramp down
// reports ramp_done, one asked to disable reports "ready to switch on" (unless `stuck`).
struct FakeService : ShutdownIo {
  std::vector<std::unique_ptr<AxisShared>> axes;
  std::set<std::size_t> stuck_enabled;  // these never leave operation enabled
  std::int64_t t_ns = 0;
  std::uint64_t n_cycles = 0;
  bool rt_stopped = false;
  std::vector<std::pair<Level, std::string>> lines;
  std::vector<AxisRequest> requests_seen_by_axis0;

  void sleep_ms(int ms) override {
    t_ns += static_cast<std::int64_t>(ms) * 1'000'000;
    if (rt_stopped) return;
    ++n_cycles;
    for (std::size_t i = 0; i < axes.size(); ++i) {
      AxisShared& a = *axes[i];
      const AxisRequest r = a.request.load();
      if (i == 0 && (requests_seen_by_axis0.empty() || requests_seen_by_axis0.back() != r))
        requests_seen_by_axis0.push_back(r);
      if (r == AxisRequest::ramp_down) a.ramp_done = true;
      if (r == AxisRequest::disable && !stuck_enabled.count(i)) a.statusword = kSwReadyToSwitchOn;
    }
  }
  std::int64_t now_ns() override { return t_ns; }
  std::uint64_t cycles() override { return n_cycles; }
  void stop_rt_loop() override { rt_stopped = true; }
  void log(Level level, const std::string& line) override { lines.emplace_back(level, line); }

  std::vector<AxisShared*> shared() {
    std::vector<AxisShared*> v;
    for (auto& a : axes) v.push_back(a.get());
    return v;
  }
  bool logged(Level level, const std::string& text) const {
    for (const auto& [l, s] : lines)
      if (l == level && s.find(text) != std::string::npos) return true;
    return false;
  }
};

// The non-RT socket: sends to the nodes in `refuse` always fail (e.g. transmit queue full).
struct FakeNrt : canopen::FrameIo {
  std::set<std::uint8_t> refuse;
  FakeService* svc = nullptr;
  std::vector<can::CanFrame> sent;
  std::vector<std::uint8_t> attempts;  // node of every send attempt, in order
  bool sent_while_rt_running = false;
  bool send(const can::CanFrame& f) override {
    const std::uint8_t node = f.len == 2 ? f.data[1] : 0;
    attempts.push_back(node);
    if (svc && !svc->rt_stopped) sent_while_rt_running = true;
    if (refuse.count(node)) return false;
    sent.push_back(f);
    return true;
  }
  bool receive(can::CanFrame&, std::int64_t) override { return false; }
  std::int64_t now_ns() override { return 0; }
  std::string last_error() const override { return "CAN 'vcan0': send: No buffer space available (ENOBUFS)"; }
};

DaemonConfig three_axes(FakeService& svc) {
  DaemonConfig cfg;
  for (std::uint8_t node = 1; node <= 3; ++node) {
    AxisConfig ax;
    ax.name = "j" + std::to_string(node);
    ax.node_id = node;
    cfg.axes.push_back(ax);
    auto sh = std::make_unique<AxisShared>();
    sh->request = AxisRequest::run;
    sh->statusword = kSwOperationEnabled;
    svc.axes.push_back(std::move(sh));
  }
  return cfg;
}

std::size_t count(const std::vector<std::uint8_t>& v, std::uint8_t x) {
  std::size_t n = 0;
  for (auto e : v) n += e == x ? 1 : 0;
  return n;
}

}  // namespace

TEST(Shutdown, ramps_then_disables_then_stops_the_rt_loop_then_sends_nmt_pre_operational_to_every_node) {
  FakeService svc;
  const DaemonConfig cfg = three_axes(svc);
  FakeNrt nrt;
  nrt.svc = &svc;
  const ShutdownResult r = shutdown_axes_non_rt(cfg, svc.shared(), nrt, svc);
  EXPECT_TRUE(r.ramp_done_in_time);
  EXPECT_TRUE(r.disabled_in_time);
  EXPECT_EQ(r.nmt_unsent, 0u);
  EXPECT_EQ(svc.requests_seen_by_axis0,
            (std::vector<AxisRequest>{AxisRequest::ramp_down, AxisRequest::disable, AxisRequest::off}));
  for (const auto& a : svc.axes) EXPECT_EQ(a->request.load(), AxisRequest::off);
  EXPECT_TRUE(svc.rt_stopped);
  EXPECT_FALSE(nrt.sent_while_rt_running);
  ASSERT_EQ(nrt.sent.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(nrt.sent[i].id, 0x000u);
    ASSERT_EQ(nrt.sent[i].len, 2);
    EXPECT_EQ(nrt.sent[i].data[0], 0x80);  // enter pre-operational
    EXPECT_EQ(nrt.sent[i].data[1], i + 1);
  }
  EXPECT_TRUE(svc.logged(ShutdownIo::Level::info, "shutdown: drives disabled, NMT pre-operational"));
  EXPECT_FALSE(svc.logged(ShutdownIo::Level::warn, "in time"));
}

TEST(Shutdown, nmt_frame_that_cannot_be_sent_is_retried_logged_with_node_and_error_and_the_other_nodes_still_get_theirs) {
  FakeService svc;
  const DaemonConfig cfg = three_axes(svc);
  FakeNrt nrt;
  nrt.svc = &svc;
  nrt.refuse = {2};  // the middle node: the ones before and after it must still be sent
  const ShutdownResult r = shutdown_axes_non_rt(cfg, svc.shared(), nrt, svc);
  // The function carries on and reports the count; nothing else of the shutdown is given up.
  EXPECT_EQ(r.nmt_unsent, 1u);
  EXPECT_TRUE(r.ramp_done_in_time);
  EXPECT_TRUE(r.disabled_in_time);
  for (const auto& a : svc.axes) EXPECT_EQ(a->request.load(), AxisRequest::off);
  // 1 attempt + 10 retries for node 2, in order between nodes 1 and 3.
  EXPECT_EQ(count(nrt.attempts, 2), 11u);
  EXPECT_EQ(nrt.attempts.front(), 1);
  EXPECT_EQ(nrt.attempts.back(), 3);
  ASSERT_EQ(nrt.sent.size(), 2u);
  EXPECT_EQ(nrt.sent[0].data[1], 1);
  EXPECT_EQ(nrt.sent[1].data[1], 3);
  EXPECT_TRUE(svc.logged(ShutdownIo::Level::error,
                         "shutdown: NMT enter pre-operational to node 2 not sent: CAN 'vcan0': send: No buffer "
                         "space available (ENOBUFS)"));
  EXPECT_FALSE(svc.logged(ShutdownIo::Level::error, "to node 1 not sent"));
  EXPECT_FALSE(svc.logged(ShutdownIo::Level::error, "to node 3 not sent"));
  EXPECT_TRUE(svc.logged(ShutdownIo::Level::error,
                         "shutdown: drives disabled; NMT pre-operational not sent to 1 of 3 node(s)"));
  EXPECT_FALSE(svc.logged(ShutdownIo::Level::info, "shutdown: drives disabled, NMT pre-operational"));
}

TEST(Shutdown, nmt_frame_sent_on_a_retry_counts_as_sent) {
  FakeService svc;
  const DaemonConfig cfg = three_axes(svc);
  struct FlakyNrt : FakeNrt {
    int failures_left = 3;
    bool send(const can::CanFrame& f) override {
      if (f.data[1] == 1 && failures_left-- > 0) {
        attempts.push_back(1);
        return false;
      }
      return FakeNrt::send(f);
    }
  } nrt;
  const ShutdownResult r = shutdown_axes_non_rt(cfg, svc.shared(), nrt, svc);
  EXPECT_EQ(r.nmt_unsent, 0u);
  EXPECT_EQ(count(nrt.attempts, 1), 4u);
  EXPECT_EQ(nrt.sent.size(), 3u);
  EXPECT_TRUE(svc.logged(ShutdownIo::Level::info, "shutdown: drives disabled, NMT pre-operational"));
}

TEST(Shutdown, drive_that_does_not_disable_is_warned_about_after_the_timeout_and_shutdown_continues) {
  FakeService svc;
  const DaemonConfig cfg = three_axes(svc);
  svc.stuck_enabled = {1};
  FakeNrt nrt;
  nrt.svc = &svc;
  const std::int64_t t0 = svc.t_ns;
  const ShutdownResult r = shutdown_axes_non_rt(cfg, svc.shared(), nrt, svc);
  EXPECT_TRUE(r.ramp_done_in_time);
  EXPECT_FALSE(r.disabled_in_time);
  EXPECT_GE(svc.t_ns - t0, 500'000'000);  // waited the 500 ms (not lockstep)
  EXPECT_TRUE(svc.logged(ShutdownIo::Level::warn, "shutdown: drive(s) did not report 'ready to switch on' in time"));
  EXPECT_EQ(nrt.sent.size(), 3u);
  for (const auto& a : svc.axes) EXPECT_EQ(a->request.load(), AxisRequest::off);
}

TEST(Shutdown, axis_that_was_off_is_not_asked_to_ramp_or_disable) {
  FakeService svc;
  const DaemonConfig cfg = three_axes(svc);
  svc.axes[0]->request = AxisRequest::off;
  svc.axes[0]->statusword = kSwOperationEnabled;  // would block the disable wait if it were waited for
  FakeNrt nrt;
  const ShutdownResult r = shutdown_axes_non_rt(cfg, svc.shared(), nrt, svc);
  EXPECT_TRUE(r.disabled_in_time);
  EXPECT_EQ(svc.requests_seen_by_axis0, (std::vector<AxisRequest>{AxisRequest::off}));
  EXPECT_EQ(nrt.sent.size(), 3u);  // NMT goes to every configured node
}
