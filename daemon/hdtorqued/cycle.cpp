#include "daemon/hdtorqued/cycle.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "daemon/rt/clock.h"
#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/sync.h"

namespace hdtorque::daemon {

BusCycle::BusCycle(const DaemonConfig& cfg, std::vector<std::unique_ptr<AxisLaw>> laws,
                   CycleIo& io, TelemetryRing& telemetry, CycleStats& stats)
    : laws_(std::move(laws)), io_(io), telemetry_(telemetry), stats_(stats) {
  period_ns_ = static_cast<std::int64_t>(cfg.cycle.period_us) * 1000;
  tpdo_deadline_ns_ = cfg.cycle.lockstep
                          ? static_cast<std::int64_t>(cfg.cycle.lockstep_tpdo_timeout_ms) * 1000000
                          : static_cast<std::int64_t>(cfg.cycle.tpdo_deadline_us) * 1000;
  decimation_ = cfg.telemetry.decimation ? cfg.telemetry.decimation : 1;
  max_missed_ = cfg.cycle.max_missed_tpdos;
  lockstep_ = cfg.cycle.lockstep;
  sync_overflow_ = cfg.cycle.sync_counter_overflow >= 2 ? cfg.cycle.sync_counter_overflow : 0;
  ramp_cycles_ = static_cast<std::int64_t>(cfg.shutdown.ramp_ms) * 1000 /
                 static_cast<std::int64_t>(cfg.cycle.period_us);
  master_hb_ = MasterHeartbeat(cfg.canopen.master_node_id,
                               static_cast<std::int64_t>(cfg.canopen.master_heartbeat_ms) * 1000000);
  off_cycles_ = cfg.safety.off_cycles;
  off_controlword_ = static_cast<std::uint16_t>(cfg.safety.off_controlword);
  for (const auto& ax : cfg.axes) {
    AxisRt a;
    a.node = ax.node_id;
    a.pdo = make_cst_pdo_layout(ax);
    a.limit_nm = ax.scaling.torque_limit_nm;
    a.rad_per_count = 2.0 * std::numbers::pi / ax.scaling.counts_per_rev;
    a.has_counter = ax.sample_counter_mapped() && sync_overflow_ != 0;
    a.has_tpdo2 = a.pdo.has_tpdo2();
    a.has_sensor_node = a.pdo.has_sensor_node();
    a.pos_identity = ax.pdo.position_bits == 32 && ax.pdo.position_side == PdoMapping::Side::motor;
    a.counts_scale = ax.pdo.position_side == PdoMapping::Side::output ? ax.scaling.gear_ratio : 1.0;
    a.u_envelope.assign(static_cast<std::size_t>(std::clamp<std::int64_t>(ramp_cycles_, 1, kRampEnvelopeMax)), 0.0);
    auto sh = std::make_unique<AxisShared>();
    sh->rated_output_nm.store(a.pdo.rated_output_nm, std::memory_order_relaxed);
    sh->tare_max_travel_rad.store(cfg.identification.locked_max_travel_rad, std::memory_order_relaxed);
    axes_.push_back(a);
    shared_.push_back(std::move(sh));
  }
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

  // 2. SYNC (COB-ID 0x080, no data) — only while some axis takes part: a lockstep drive's plant
  // time advances with every SYNC, and an unconfigured drive has no use for it.
  std::size_t expected = 0;
  bool closing = false;  // an axis in its off sequence: SYNC goes on so the drive latches its RPDOs
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    axes_[i].active = shared_[i]->request.load(std::memory_order_acquire) != AxisRequest::off;
    if (axes_[i].active) ++expected;  // TPDO1 (with a counter: a fresh TPDO1 + TPDO2 pair)
    if (axes_[i].active && axes_[i].has_sensor_node) ++expected;  // and the sensor node's TPDO
    else if (axes_[i].rpdo_sent) closing = true;
  }
  if (expected == 0 && !closing) {
    for (std::size_t i = 0; i < axes_.size(); ++i) step_axis(i, woke_ns, woke_ns);
    stats_.cycles.fetch_add(1, std::memory_order_release);
    return;
  }
  can::CanFrame sync;
  sync.id = canopen::kCobSync;
  sync.len = 0;
  if (sync_overflow_ != 0) {
    sync_counter_ = canopen::next_sync_counter(sync_counter_, sync_overflow_);
    sync.len = 1;
    sync.data[0] = sync_counter_;
  }
  const std::int64_t sync_ns = io_.now_ns();
  if (!io_.send_from_rt(sync)) stats_.tx_dropped.fetch_add(1, std::memory_order_relaxed);
  ++k_;
  sync_count_.store(k_, std::memory_order_relaxed);

  // 3. TPDOs of every active axis until the deadline.
  std::size_t got = 0;
  const std::int64_t until = sync_ns + tpdo_deadline_ns_;
  while (got < expected && io_.receive_until_from_rt(f, until)) {
    if (f.error || f.rtr) {
      stats_.foreign_frames.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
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
    if (!ours) stats_.foreign_frames.fetch_add(1, std::memory_order_relaxed);
  }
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

  // 4. Control and RPDOs.
  for (std::size_t i = 0; i < axes_.size(); ++i) step_axis(i, woke_ns, sync_ns);
  const std::int64_t done = io_.now_ns();
  stats_.turnaround.record_from_rt(done - sync_ns);
  last_turn_us_ = static_cast<float>(static_cast<double>(done - sync_ns) * 1e-3);
  if (done > deadline_ns + period_ns_) stats_.overruns.fetch_add(1, std::memory_order_relaxed);
  stats_.cycles.fetch_add(1, std::memory_order_release);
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
  const int lateness = canopen::sync_counter_lateness(sync_counter_, counter, sync_overflow_);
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
  const AxisRequest req = sh.request.load(std::memory_order_acquire);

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
  if (req == AxisRequest::off) {
    a.was_controlling = false;
    a.u_applied = 0.0;
    sh.controlling.store(false, std::memory_order_release);
    law.cycle_from_rt(LawCycleInfo{});  // not controlled, not requested to run
    law.applied_from_rt(LawApplied{k_, sync_ns, a.y, 0.0, a.sw, kLawFaultNotControlling});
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
    return;  // after it, nothing is sent for an axis that is not configured
  }

  bool missed = false;
  const std::uint32_t elapsed = a.consecutive_missed + 1;  // cycles since the previous fresh sample
  if (a.got) {
    a.consecutive_missed = 0;
    sh.tpdo_seen.store(true, std::memory_order_release);
    sh.statusword.store(a.sw, std::memory_order_release);
  } else {
    missed = true;
    ++a.consecutive_missed;
    sh.missed_tpdos.fetch_add(1, std::memory_order_relaxed);
    stats_.missed_tpdos.fetch_add(1, std::memory_order_relaxed);
  }
  const bool stale = !sh.tpdo_seen.load(std::memory_order_relaxed) ||
                     a.consecutive_missed > max_missed_;
  sh.stale.store(stale, std::memory_order_release);

  a.sm.set_target(req == AxisRequest::disable ? cia402::Target::ReadyToSwitchOn
                                               : cia402::Target::OperationEnabled);
  // A missed TPDO gives no new statusword: the state machine is not stepped on old data.
  const std::uint16_t cw = a.got ? a.sm.step_from_rt(a.sw) : a.sm.last_controlword();

  // Tare (AxisShared::tare_cycles): torque 0 while the sensor is averaged, the first
  // kTareSettleCycles samples not counted; then the law starts afresh.
  bool taring = false;
  if (const std::uint32_t n = sh.tare_cycles.load(std::memory_order_acquire); n != 0) {
    if (!a.taring) {
      a.taring = true;
      a.tare_sum = 0.0;
      a.tare_n = 0;
      a.tare_seen = 0;
      a.theta_tare0 = a.theta;
    }
    taring = true;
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
  } else {
    a.taring = false;
  }
  const bool may_control = a.sm.torque_allowed() && !stale && !taring &&
                           (req == AxisRequest::run || req == AxisRequest::ramp_down);
  LawCycleInfo info;
  info.controlling = may_control;
  info.fresh = !missed;
  info.run_requested = req == AxisRequest::run;
  info.drive_enabled = a.sm.torque_allowed();
  info.drive_fault = (a.sw & 0x0008u) != 0;
  info.stale = stale;
  law.cycle_from_rt(info);
  double u = 0.0;
  bool held = false;  // the law is told about a held command below, once u is final
  if (may_control) {
    const bool fresh_start = !a.was_controlling;
    if (fresh_start) {
      law.reset_from_rt();
      a.last = LawOutput{};  // nothing from before the reset is sent (a missed first cycle sends 0)
      sh.law_resets.fetch_add(1, std::memory_order_relaxed);
    }
    // Stop ramp: the law's own bound, |u| <= |u0| (1 − n / N), adaptation held.
    double bound = std::numeric_limits<double>::infinity();
    if (req == AxisRequest::ramp_down) {
      const std::int64_t n = static_cast<std::int64_t>(k_) - a.ramp_start_k;
      const double scale =
          ramp_cycles_ <= 0 ? 0.0
                            : std::max(0.0, 1.0 - static_cast<double>(n) /
                                                      static_cast<double>(ramp_cycles_));
      bound = a.ramp_from_nm * scale;
      if (scale <= 0.0) sh.ramp_done.store(true, std::memory_order_release);
    }
    if (!missed) {
      LawInput in;
      in.t_s = static_cast<double>(k_) * static_cast<double>(period_ns_) * 1e-9;
      in.y_nm = a.y;
      in.counts = a.last_counts;
      in.elapsed_cycles = fresh_start ? 1 : elapsed;
      in.limit_nm = bound;
      in.hold_adaptation = req == AxisRequest::ramp_down;
      a.last = law.step_from_rt(in);
    } else {
      law.missed_from_rt(a.last);  // a law may replace the held command (identification run)
      held = !fresh_start;  // a law just reset has no step to hold
    }
    u = a.last.u_nm;  // a missed sample (within max_missed) holds the previous command
    u = std::clamp(u, -bound, bound);
  } else if (req == AxisRequest::ramp_down) {
    sh.ramp_done.store(true, std::memory_order_release);
  }
  a.was_controlling = may_control;
  sh.controlling.store(may_control, std::memory_order_release);
  if (!std::isfinite(u)) u = 0.0;
  u = std::clamp(u, -a.limit_nm, a.limit_nm);
  a.u_applied = u;
  a.u_envelope[a.u_envelope_pos] = std::abs(u);  // the stop ramp's starting bound
  a.u_envelope_pos = (a.u_envelope_pos + 1) % a.u_envelope.size();
  if (held) law.hold_from_rt(u);  // applied from the next SYNC on, like a computed command
  law.applied_from_rt(LawApplied{k_, sync_ns, a.y, u, a.sw,
                                 (info.drive_fault ? kLawFaultDrive : 0u) | (stale ? kLawFaultStale : 0u) |
                                     (may_control ? 0u : kLawFaultNotControlling)});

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
