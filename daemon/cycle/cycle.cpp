#include "daemon/cycle/cycle.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "daemon/rt/clock.h"
#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/sync.h"

namespace hdtorque::daemon {

BusCycle::BusCycle(const BusCycleConfig& cfg, std::vector<std::unique_ptr<AxisLaw>> laws,
                   CycleIo& io, TelemetryRing& telemetry, CycleStats& stats, std::vector<ReferenceSource*> sources)
    : laws_(std::move(laws)), sources_(std::move(sources)), io_(io), telemetry_(telemetry), stats_(stats) {
  period_ns_ = static_cast<std::int64_t>(cfg.period_us) * 1000;
  sync_ = canopen::SyncProducer(cfg.sync_counter_overflow);
  tpdo_deadline_ns_ = cfg.lockstep
                          ? static_cast<std::int64_t>(cfg.lockstep_tpdo_timeout_ms) * 1000000
                          : static_cast<std::int64_t>(cfg.tpdo_deadline_us) * 1000;
  decimation_ = cfg.decimation ? cfg.decimation : 1;
  max_missed_ = cfg.max_missed_tpdos;
  lockstep_ = cfg.lockstep;
  ramp_cycles_ = static_cast<std::int64_t>(cfg.ramp_ms) * 1000 /
                 static_cast<std::int64_t>(cfg.period_us);
  master_hb_ = MasterHeartbeat(cfg.master_node_id,
                               static_cast<std::int64_t>(cfg.master_heartbeat_ms) * 1000000);
  off_cycles_ = cfg.off_cycles;
  off_controlword_ = cfg.off_controlword;
  for (const auto& ax : cfg.axes) {
    AxisRt a;
    a.node = ax.node_id;
    a.pdo = ax.pdo;
    a.limit_nm = ax.torque_limit_nm;
    a.rad_per_count = 2.0 * std::numbers::pi / ax.counts_per_rev;
    a.has_counter = ax.sample_counter_mapped && sync_.counter_overflow() != 0;
    a.has_tpdo2 = a.pdo.has_tpdo2();
    a.has_sensor_node = a.pdo.has_sensor_node();
    a.pos_identity = ax.position_identity;
    a.counts_scale = ax.counts_scale;
    a.u_envelope.assign(static_cast<std::size_t>(std::clamp<std::int64_t>(ramp_cycles_, 1, kRampEnvelopeMax)), 0.0);
    auto sh = std::make_unique<AxisShared>();
    sh->rated_output_nm.store(a.pdo.rated_output_nm, std::memory_order_relaxed);
    sh->tare_max_travel_rad.store(ax.tare_max_travel_rad, std::memory_order_relaxed);
    axes_.push_back(a);
    shared_.push_back(std::move(sh));
  }
  sources_.resize(axes_.size(), nullptr);
}

void BusCycle::decode_tpdo(AxisRt& a, const can::CanFrame& f, const can::CanFrame* t2) noexcept {
  Tpdo1Sample t;
  // Callers pass TPDO1s only (is_tpdo1_from_rt), with their TPDO2 when the layout has one.
  if (!decode_sample_from_rt(a.pdo, f, t2, t)) return;
  a.sw = t.statusword;
  if (!a.has_sensor_node) {  // (else the sensor node's TPDO sets y)
    a.y = t.sensor_torque_nm;
    a.y_untared = t.sensor_torque_nm + a.pdo.tare_nm;
  }
  a.torque_actual = t.torque_actual_nm;
  if (!a.pos_identity) {
    // 16-bit or output-side position: unwrapped here, handed to the law as motor counts.
    const std::int32_t raw = t.position_counts;
    if (!a.have_pos) {
      a.pos_acc = raw;
      a.have_pos = true;
    } else if (a.pdo.position_bits == 16) {
      a.pos_acc += static_cast<std::int16_t>(static_cast<std::uint16_t>(static_cast<std::uint32_t>(raw) -
                                                                        static_cast<std::uint32_t>(a.last_raw)));
    } else {
      a.pos_acc += static_cast<std::int32_t>(static_cast<std::uint32_t>(raw) - static_cast<std::uint32_t>(a.last_raw));
    }
    a.last_raw = raw;
    const double motor = static_cast<double>(a.pos_acc) * a.counts_scale;
    a.theta = motor * a.rad_per_count;
    // Motor counts wrap as a 32-bit 0x6064 would (the law's estimator takes wrap-safe differences).
    a.last_counts = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(motor))));
    a.got = true;
    return;
  }
  const std::int32_t counts = t.position_counts;
  if (!a.have_pos) {
    a.theta = static_cast<double>(counts) * a.rad_per_count;
    a.have_pos = true;
  } else {
    // Wrap-safe difference of two int32 counters.
    const auto d = static_cast<std::int32_t>(static_cast<std::uint32_t>(counts) -
                                             static_cast<std::uint32_t>(a.last_counts));
    a.theta += static_cast<double>(d) * a.rad_per_count;
  }
  a.last_counts = counts;
  a.got = true;
}

void BusCycle::cycle_from_rt(std::int64_t deadline_ns, std::int64_t woke_ns) noexcept {
  const std::int64_t late = woke_ns - deadline_ns;
  stats_.wakeup.record_from_rt(late);
  last_late_us_ = static_cast<float>(static_cast<double>(late) * 1e-3);
  if (can::CanFrame hb; master_hb_.due_from_rt(woke_ns, hb) && !io_.send_from_rt(hb))
    stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);

  // Read: the frames left over, SYNC, this cycle's TPDOs.
  drain_late_frames_from_rt();
  begin_samples_from_rt();
  bool closing = false;  // an axis in its off sequence: SYNC goes on so the drive latches its RPDOs
  const std::size_t expected = expected_tpdos_from_rt(closing);
  if (expected == 0 && !closing) {
    for (std::size_t i = 0; i < axes_.size(); ++i) step_axis(i, woke_ns, woke_ns);
    stats_.cycles.fetch_add(1, std::memory_order_release);
    return;
  }
  const std::int64_t sync_ns = send_sync_from_rt();
  receive_tpdos_from_rt(expected, sync_ns + tpdo_deadline_ns_);
  end_samples_from_rt();

  // 4. Control and RPDOs.
  for (std::size_t i = 0; i < axes_.size(); ++i) step_axis(i, woke_ns, sync_ns);
  const std::int64_t done = io_.now_ns();
  stats_.turnaround.record_from_rt(done - sync_ns);
  last_turn_us_ = static_cast<float>(static_cast<double>(done - sync_ns) * 1e-3);
  if (done > deadline_ns + period_ns_) stats_.overruns.fetch_add(1, std::memory_order_relaxed);
  stats_.cycles.fetch_add(1, std::memory_order_release);
}


void BusCycle::drain_late_frames_from_rt() noexcept {
  // 1. Frames that arrived after the previous deadline are stale: drop them.
  can::CanFrame f;
  while (io_.receive_until_from_rt(f, 0)) {
    bool ours = false;
    for (std::size_t i = 0; i < axes_.size(); ++i) {
      if (f.error || f.rtr) continue;
      if (is_tpdo1_from_rt(axes_[i].pdo, f)) {  // a TPDO1 (shorter frames: not a TPDO, foreign)
        // Not late for an axis that took no part last cycle (its off sequence waits for no TPDO).
        if (axes_[i].active) {
          shared_[i]->late_tpdos.fetch_add(1, std::memory_order_relaxed);
          ++axes_[i].drained;
        }
        ours = true;
      } else if (axes_[i].has_tpdo2 && is_tpdo2_from_rt(axes_[i].pdo, f)) {
        ours = true;  // the TPDO2 (counter, sensor) of a late TPDO1 (counted there)
      } else if (axes_[i].has_sensor_node && is_sensor_tpdo_from_rt(axes_[i].pdo, f)) {
        ours = true;  // a sensor node's TPDO after the deadline
        if (axes_[i].active) shared_[i]->late_tpdos.fetch_add(1, std::memory_order_relaxed);
      }
    }
    if (!ours) stats_.foreign_frames.fetch_add(1, std::memory_order_relaxed);
  }
}

void BusCycle::begin_samples_from_rt() noexcept {
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRt& a = axes_[i];
    // Scaling the non-RT side may have set (the drive's rated torque after the start-up, the tare).
    a.pdo.rated_output_nm = shared_[i]->rated_output_nm.load(std::memory_order_acquire);
    a.pdo.tare_nm = shared_[i]->tare_nm.load(std::memory_order_acquire);
    a.got = false;
    a.got_sensor = false;
    a.have_t1 = false;
    a.late = false;
    a.min_lateness = 0;
    // Without the counter, after 1..max_missed cycles without a TPDO1 the drive may still owe their
    // answers: the one to this SYNC is the last of (missed + 1) TPDO1s, less those drained above.
    // Not in lockstep: there the TPDO timeout is long (lockstep_tpdo_timeout_ms), a TPDO1 missing
    // by then was lost rather than late, and waiting for owed answers would stall every cycle after
    // a loss for the whole timeout (the drives' enable timers run on wall-clock time meanwhile).
    const bool gap = !lockstep_ && !a.has_counter && a.consecutive_missed > 0 && a.consecutive_missed <= max_missed_;
    a.owed = gap ? a.consecutive_missed + 1 - std::min(a.drained, a.consecutive_missed) : 1;
    a.seen = 0;
    a.drained = 0;
  }

}

std::size_t BusCycle::expected_tpdos_from_rt(bool& closing) noexcept {
  // 2. SYNC (COB-ID 0x080, no data) — only while some axis takes part: a lockstep drive's plant
  // time advances with every SYNC, and an unconfigured drive has no use for it.
  std::size_t expected = 0;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    axes_[i].active = shared_[i]->request.load(std::memory_order_acquire) != AxisRequest::off;
    if (axes_[i].active) ++expected;  // TPDO1 (with a counter: a fresh TPDO1 + TPDO2 pair)
    if (axes_[i].active && axes_[i].has_sensor_node) ++expected;  // and the sensor node's TPDO
    else if (axes_[i].rpdo_sent) closing = true;
  }
  return expected;
}

std::int64_t BusCycle::send_sync_from_rt() noexcept {
  // SYNC: 0 bytes, or 1 byte with the counter 1, 2, ..., sync_counter_overflow, 1, ... (sync.h).
  const can::CanFrame sync = sync_.next_from_rt();
  const std::int64_t sync_ns = io_.now_ns();
  if (!io_.send_from_rt(sync)) stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
  ++k_;
  sync_count_.store(k_, std::memory_order_relaxed);
  return sync_ns;
}

void BusCycle::receive_tpdos_from_rt(std::size_t expected, std::int64_t until) noexcept {
  // TPDOs of every active axis until the deadline.
  can::CanFrame f;
  std::size_t got = 0;
  while (got < expected && io_.receive_until_from_rt(f, until)) {
    if (f.error || f.rtr) {
      stats_.foreign_frames.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (!take_tpdo_from_rt(f, got)) stats_.foreign_frames.fetch_add(1, std::memory_order_relaxed);
  }
}

bool BusCycle::take_tpdo_from_rt(const can::CanFrame& f, std::size_t& got) noexcept {
  bool ours = false;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRt& a = axes_[i];
    if (a.has_sensor_node && is_sensor_tpdo_from_rt(a.pdo, f)) {
      ours = true;
      double nm = 0.0;
      (void)decode_sensor_tpdo_from_rt(a.pdo, f, nm);  // its TPDO by the test above
      a.y = nm;  // the newest one after this SYNC
      a.y_untared = nm + a.pdo.tare_nm;
      if (!a.got_sensor && a.active) ++got;
      a.got_sensor = true;
      continue;
    }
    if (is_tpdo1_from_rt(a.pdo, f)) {
      ours = true;
      if (a.has_counter) {
        if (a.got) continue;  // a fresh sample was taken already
        a.tpdo = f;           // waits for its counter frame
        a.have_t1 = true;
      } else if (a.has_tpdo2) {
        a.tpdo = f;           // waits for its TPDO2 (the sensor): a sample needs both
        a.have_t1 = true;
      } else {
        on_uncounted_sample(i, f, nullptr, got);
      }
    } else if (a.has_tpdo2 && is_tpdo2_from_rt(a.pdo, f)) {
      ours = true;
      if (a.has_counter) {
        if (a.got) continue;
        std::uint8_t counter = 0;
        (void)decode_tpdo2_from_rt(a.pdo, f, counter);  // a TPDO2 by the test above
        if (on_sample_counter(a, *shared_[i], counter, f) && a.active) ++got;
      } else if (a.have_t1) {  // (a TPDO2 without its TPDO1 is no sample)
        a.have_t1 = false;
        on_uncounted_sample(i, a.tpdo, &f, got);
      }
    }
  }
  return ours;
}

void BusCycle::end_samples_from_rt() noexcept {
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRt& a = axes_[i];
    if (!a.has_counter) continue;
    if (a.have_t1 && !a.got)  // a TPDO1 whose counter frame never came: its age is unknown
      shared_[i]->bad_sample_counters.fetch_add(1, std::memory_order_relaxed);
    if (a.late && !a.got) {
      // The newest sample this cycle was min_lateness SYNCs old.
      AxisShared& sh = *shared_[i];
      sh.last_lateness_cycles.store(a.min_lateness, std::memory_order_relaxed);
      if (a.min_lateness > sh.max_lateness_cycles.load(std::memory_order_relaxed))
        sh.max_lateness_cycles.store(a.min_lateness, std::memory_order_relaxed);
    }
  }

  // A sample is complete with the sensor node's TPDO only: without it this cycle is a missed sample.
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    AxisRt& a = axes_[i];
    if (!a.has_sensor_node || !a.active) continue;
    shared_[i]->sensor_missing.store(a.got && !a.got_sensor, std::memory_order_relaxed);
    if (!a.got_sensor) a.got = false;
  }

}

void BusCycle::on_uncounted_sample(std::size_t i, const can::CanFrame& t1, const can::CanFrame* t2,
                                   std::size_t& got) noexcept {
  AxisRt& a = axes_[i];
  if (a.owed > 1) {
    // After missed cycles the first TPDO1s may be the late answers to earlier SYNCs: the
    // newest received is used; the wait ends with the owed count or at the deadline.
    if (a.got) shared_[i]->late_tpdos.fetch_add(1, std::memory_order_relaxed);
    decode_tpdo(a, t1, t2);
    if (++a.seen == a.owed && a.active) ++got;
  } else {
    if (!a.got && a.active) ++got;
    decode_tpdo(a, t1, t2);
  }
}

bool BusCycle::on_sample_counter(AxisRt& a, AxisShared& sh, std::uint8_t counter, const can::CanFrame& t2) noexcept {
  const bool paired = a.have_t1;
  a.have_t1 = false;
  const int lateness = canopen::sync_counter_lateness(sync_.counter(), counter, sync_.counter_overflow());
  if (!paired || lateness < 0) {  // a counter frame without its TPDO1, or not 1..overflow
    sh.bad_sample_counters.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  if (lateness == 0) {  // fresh: sampled on the SYNC just sent
    decode_tpdo(a, a.tpdo, &t2);
    return true;
  }
  // Sampled `lateness` SYNCs ago: counted, not used; the fresh pair may still come this cycle.
  sh.late_tpdos.fetch_add(1, std::memory_order_relaxed);
  const auto k = static_cast<std::uint32_t>(lateness);
  if (!a.late || k < a.min_lateness) a.min_lateness = k;
  a.late = true;
  return false;
}

void BusCycle::step_axis(std::size_t i, std::int64_t /*woke_ns*/, std::int64_t sync_ns) noexcept {
  AxisRt& a = axes_[i];
  AxisShared& sh = *shared_[i];
  AxisLaw& law = *laws_[i];
  ReferenceSource* const source = sources_[i];
  const AxisRequest req = sh.request.load(std::memory_order_acquire);
  take_requests_from_rt(a, sh, law, req);
  if (req == AxisRequest::off) {
    off_axis_from_rt(a, sh, law, source, sync_ns);
    return;  // after it, nothing is sent for an axis that is not configured
  }

  // Read: this cycle's sample, the CiA 402 state machine, the tare, the reference source.
  AxisCycle c;
  c.missed = !a.got;
  const std::uint32_t elapsed = a.consecutive_missed + 1;  // cycles since the previous fresh sample
  if (a.got) {
    a.consecutive_missed = 0;
    sh.tpdo_seen.store(true, std::memory_order_release);
    sh.statusword.store(a.sw, std::memory_order_release);
  } else {
    ++a.consecutive_missed;
    sh.missed_tpdos.fetch_add(1, std::memory_order_relaxed);
    stats_.missed_tpdos.fetch_add(1, std::memory_order_relaxed);
  }
  c.stale = !sh.tpdo_seen.load(std::memory_order_relaxed) ||
            a.consecutive_missed > max_missed_;
  sh.stale.store(c.stale, std::memory_order_release);
  a.sm.set_target(req == AxisRequest::disable ? cia402::Target::ready_to_switch_on
                                               : cia402::Target::operation_enabled);
  // A missed TPDO gives no new statusword: the state machine is not stepped on old data.
  c.cw = a.got ? a.sm.step_from_rt(a.sw) : a.sm.last_controlword();
  const bool taring = tare_from_rt(a, sh, req, c.missed);
  c.may_control = a.sm.torque_allowed() && !c.stale && !taring &&
                  (req == AxisRequest::run || req == AxisRequest::ramp_down);
  c.drive_fault = (a.sw & 0x0008u) != 0;
  if (source != nullptr) source->read_from_rt();

  // Update: the law's one call (its output or the held command), then the one clamp of what is sent.
  double bound = std::numeric_limits<double>::infinity();
  const LawOutput o = update_law_from_rt(a, sh, law, req, c, elapsed, bound);
  a.was_controlling = c.may_control;
  sh.controlling.store(c.may_control, std::memory_order_release);
  const double u = clamp_command_from_rt(c.may_control ? o.u_nm : 0.0, bound, a.limit_nm);

  // Write: the applied u (the law's model gets it with the next update); state block, RPDO,
  // snapshot, telemetry.
  a.u_applied = u;
  a.u_envelope[a.u_envelope_pos] = std::abs(u);  // the stop ramp's starting bound
  a.u_envelope_pos = (a.u_envelope_pos + 1) % a.u_envelope.size();
  if (source != nullptr)
    source->publish_from_rt(ReferenceApplied{k_, sync_ns, a.y, u, a.sw,
                                             (c.drive_fault ? kLawFaultDrive : 0u) | (c.stale ? kLawFaultStale : 0u) |
                                                 (c.may_control ? 0u : kLawFaultNotControlling),
                                             o.report});
  write_axis_from_rt(i, c, u);
}

void BusCycle::take_requests_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, AxisRequest req) noexcept {
  // Run-time commands are applied in order, whatever the state.
  LawCommand cmd;
  while (sh.commands.try_pop(cmd)) law.command_from_rt(cmd);

  if (req != a.last_request) {
    if (req == AxisRequest::ramp_down) {
      a.ramp_start_k = static_cast<std::int64_t>(k_);
      a.ramp_from_nm = *std::max_element(a.u_envelope.begin(), a.u_envelope.end());
      sh.ramp_done.store(ramp_cycles_ == 0 || !a.was_controlling, std::memory_order_release);
    }
    if (req == AxisRequest::off) {
      sh.tpdo_seen.store(false, std::memory_order_release);
      a.have_pos = false;
    }
    if (req == AxisRequest::fault_reset) a.sm.request_fault_reset();
    a.last_request = req;
  }
}

void BusCycle::off_axis_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, ReferenceSource* source,
                                std::int64_t sync_ns) noexcept {
  // The law's update as every cycle: not controlled, not requested to run.
  LawInput in;
  in.applied_nm = a.u_applied;
  in.held = a.last;
  if (source != nullptr) source->read_from_rt();
  const LawOutput o = law.update_from_rt(in);
  a.was_controlling = false;
  a.u_applied = 0.0;
  sh.controlling.store(false, std::memory_order_release);
  if (source != nullptr) source->publish_from_rt(ReferenceApplied{k_, sync_ns, a.y, 0.0, a.sw, kLawFaultNotControlling, o.report});
  if (a.rpdo_sent) {
    // Off sequence: zero torque and the configured quick-stop / disable controlword.
    can::CanFrame r;
    pack_rpdo1_from_rt(a.pdo, off_controlword_, 0.0, r);
    if (!io_.send_from_rt(r)) stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
    if (++a.off_sent >= off_cycles_) {
      a.rpdo_sent = false;
      a.off_sent = 0;
      sh.rpdos_active.store(false, std::memory_order_release);
      sh.off_sequences.fetch_add(1, std::memory_order_acq_rel);
    }
  }
}

bool BusCycle::tare_from_rt(AxisRt& a, AxisShared& sh, AxisRequest req, bool missed) noexcept {
  // Tare (AxisShared::tare_cycles): torque 0 while the sensor is averaged, the first
  // kTareSettleCycles samples not counted; then the law starts afresh.
  const std::uint32_t n = sh.tare_cycles.load(std::memory_order_acquire);
  if (n == 0) {
    a.taring = false;
    return false;
  }
  if (!a.taring) {
    a.taring = true;
    a.tare_sum = 0.0;
    a.tare_n = 0;
    a.tare_seen = 0;
    a.theta_tare0 = a.theta;
  }
  const bool disturbed = missed || (req != AxisRequest::enable && req != AxisRequest::run) ||
                         std::abs(a.theta - a.theta_tare0) > sh.tare_max_travel_rad.load(std::memory_order_relaxed);
  if (!disturbed && ++a.tare_seen > kTareSettleCycles) {
    a.tare_sum += a.y_untared;
    ++a.tare_n;
  }
  if (disturbed || a.tare_n >= n) {
    sh.tare_sum_nm.store(a.tare_sum, std::memory_order_relaxed);
    sh.tare_samples.store(a.tare_n, std::memory_order_relaxed);
    sh.tare_disturbed.store(disturbed, std::memory_order_relaxed);
    a.taring = false;
    sh.tare_cycles.store(0, std::memory_order_release);
  }
  return true;
}

LawOutput BusCycle::update_law_from_rt(AxisRt& a, AxisShared& sh, AxisLaw& law, AxisRequest req,
                                       const AxisCycle& c, std::uint32_t elapsed, double& bound) noexcept {
  LawInput in;
  in.applied_nm = a.u_applied;  // the previous cycle's
  in.controlling = c.may_control;
  in.fresh = !c.missed;
  in.run_requested = req == AxisRequest::run;
  in.drive_enabled = a.sm.torque_allowed();
  in.drive_fault = c.drive_fault;
  in.stale = c.stale;
  if (!c.may_control) {
    if (req == AxisRequest::ramp_down) sh.ramp_done.store(true, std::memory_order_release);
    in.held = a.last;
    return law.update_from_rt(in);  // not applied: u = 0
  }
  in.start = !a.was_controlling;  // the law resets first
  if (in.start) {
    a.last = LawOutput{};  // nothing from before the reset is sent (a missed first cycle sends 0)
    sh.law_resets.fetch_add(1, std::memory_order_relaxed);
  }
  // Stop ramp: the law's own bound, |u| <= |u0| (1 − n / N), adaptation held.
  if (req == AxisRequest::ramp_down) {
    const std::int64_t n = static_cast<std::int64_t>(k_) - a.ramp_start_k;
    const double scale =
        ramp_cycles_ <= 0 ? 0.0
                          : std::max(0.0, 1.0 - static_cast<double>(n) /
                                                    static_cast<double>(ramp_cycles_));
    bound = a.ramp_from_nm * scale;
    if (scale <= 0.0) sh.ramp_done.store(true, std::memory_order_release);
  }
  in.held = a.last;  // a missed sample (within max_missed) holds the previous command
  in.t_s = static_cast<double>(k_) * static_cast<double>(period_ns_) * 1e-9;
  in.y_nm = a.y;
  in.counts = a.last_counts;
  in.elapsed_cycles = in.start ? 1 : elapsed;
  in.limit_nm = bound;
  in.hold_adaptation = req == AxisRequest::ramp_down;
  a.last = law.update_from_rt(in);
  return a.last;
}

void BusCycle::write_axis_from_rt(std::size_t i, const AxisCycle& c, double u) noexcept {
  AxisRt& a = axes_[i];
  AxisShared& sh = *shared_[i];
  const std::uint16_t cw = c.cw;
  const bool may_control = c.may_control, missed = c.missed, stale = c.stale;
  // RPDO1: controlword, target torque in per mille of the rated torque (cst_pdo_layout.h).
  can::CanFrame r;
  pack_rpdo1_from_rt(a.pdo, cw, u, r);
  if (!io_.send_from_rt(r)) stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
  if (!a.rpdo_sent) sh.rpdos_active.store(true, std::memory_order_release);
  a.rpdo_sent = true;
  a.off_sent = 0;

  AxisSnapshot snap;
  snap.out = a.last;
  snap.out.u_nm = u;
  snap.y_nm = a.y;
  snap.torque_actual_nm = a.torque_actual;
  snap.statusword = a.sw;
  snap.controlword = cw;
  snap.controlling = may_control;
  if (!may_control) {
    snap.out.theta_m_rad = a.theta;
  }
  sh.snapshot.publish(snap);

  if (k_ % decimation_ == 0) {
    TelemetrySample s;
    s.cycle = k_;
    s.t_s = static_cast<double>(k_) * static_cast<double>(period_ns_) * 1e-9;
    s.theta_m_rad = a.theta;
    s.omega_m_rad_s = a.last.omega_m_rad_s;
    s.r_nm = may_control ? a.last.r_nm : 0.0;
    s.y_nm = a.y;
    s.u_nm = u;
    s.u_fb_nm = may_control ? a.last.u_fb_nm : 0.0;
    s.u_ff_nm = may_control ? a.last.u_ff_nm : 0.0;
    s.xi_nm = may_control ? a.last.xi_nm : 0.0;
    s.wakeup_late_us = last_late_us_;
    s.turnaround_us = last_turn_us_;
    s.statusword = a.sw;
    s.axis = static_cast<std::uint8_t>(i);
    s.flags = static_cast<std::uint8_t>((may_control ? 1 : 0) | (missed ? 2 : 0) | (stale ? 4 : 0) |
                                        (a.late && missed ? 8 : 0));
    s.afc_mode = a.last.afc_mode;
    s.torque_actual_nm = a.torque_actual;
    if (a.has_counter) {
      s.sample_age_cycles = sh.tpdo_seen.load(std::memory_order_relaxed)
                                ? static_cast<std::int16_t>(std::min<std::uint32_t>(a.consecutive_missed, 32767))
                                : std::int16_t{-1};
      s.late_sample_cycles =
          a.late ? static_cast<std::int16_t>(std::min<std::uint32_t>(a.min_lateness, 32767)) : std::int16_t{0};
    }
    telemetry_.try_push(s);
  }
}

void BusCycle::run_from_rt(const std::atomic<bool>& stop) noexcept {
  rt::PeriodicSchedule sched(io_.now_ns() + period_ns_, period_ns_);
  while (!stop.load(std::memory_order_acquire)) {
    const std::int64_t deadline = sched.next_ns();
    io_.sleep_until_ns(deadline);
    const std::int64_t woke = io_.now_ns();
    cycle_from_rt(deadline, woke);
    // Next deadline; periods that already passed during this cycle's work are skipped, not burst.
    std::uint64_t skipped = 0;
    sched.advance(io_.now_ns(), skipped);
    if (skipped) stats_.skipped_periods.fetch_add(skipped, std::memory_order_relaxed);
  }
}

}  // namespace hdtorque::daemon
