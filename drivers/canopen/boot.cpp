#include "drivers/canopen/boot.h"

#include <cstdio>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/frame_log.h"
#include "drivers/canopen/nmt.h"

namespace hdtorque::canopen {

namespace {

std::string hex(std::uint32_t v, int digits = 8) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", digits, static_cast<unsigned>(v));
  return b;
}

std::string obj(std::uint16_t index, std::uint8_t sub) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X:%02X", static_cast<unsigned>(index), static_cast<unsigned>(sub));
  return b;
}

BootStep plain_step(BootStep::Kind kind, std::string what) {
  BootStep st;
  st.kind = kind;
  st.what = std::move(what);
  return st;
}

bool is_missing_object(const SdoError& e) {
  return !e.local && (e.code == SdoAbort::no_object || e.code == SdoAbort::no_subindex);
}

}  // namespace

bool BootConfig::is_absent(std::uint16_t index, std::uint8_t subindex) const {
  for (const ObjectRef& o : absent) {
    if (o.index == index && o.subindex == subindex) return true;
  }
  return false;
}

BootConfig BootConfig::default_cst(std::uint8_t node) {
  BootConfig c;
  c.node_id = node;
  PdoConfig rpdo;
  rpdo.direction = PdoDirection::rpdo;
  rpdo.number = 1;
  rpdo.cob_id = rpdo_cob_id(1, node);
  rpdo.mapping.add(0x6040, 0, 16);
  rpdo.mapping.add(0x6071, 0, 16);
  PdoConfig tpdo;
  tpdo.direction = PdoDirection::tpdo;
  tpdo.number = 1;
  tpdo.cob_id = tpdo_cob_id(1, node);
  tpdo.mapping.add(0x6041, 0, 16);
  tpdo.mapping.add(0x2110, 0, 16);
  tpdo.mapping.add(0x6064, 0, 32);
  c.pdos = {rpdo, tpdo};
  return c;
}

std::string BootError::message(std::uint8_t node) const {
  std::string m = "boot node " + std::to_string(node) + ": step " + std::to_string(step + 1) + " '" + step_what + "': ";
  if (sdo) {
    m += sdo.message();
    if (!reason.empty()) m += "; " + reason;
  } else {
    m += reason;
  }
  return m;
}

BootSequence::BootSequence(BootConfig cfg) : cfg_(std::move(cfg)), sdo_(cfg_.node_id, cfg_.sdo.timeout_ns) {}

namespace {

std::vector<std::uint8_t> u8(std::uint64_t v) { return std::vector<std::uint8_t>{static_cast<std::uint8_t>(v)}; }
std::vector<std::uint8_t> u16(std::uint64_t v) {
  const auto b = to_le(static_cast<std::uint16_t>(v));
  return std::vector<std::uint8_t>(b.begin(), b.end());
}
std::vector<std::uint8_t> u32(std::uint64_t v) {
  const auto b = to_le(static_cast<std::uint32_t>(v));
  return std::vector<std::uint8_t>(b.begin(), b.end());
}

// Builds the boot steps from the configuration, one group of objects after the other.
class StepBuilder {
 public:
  StepBuilder(const BootConfig& cfg, std::vector<BootStep>& steps, std::vector<std::string>& absent_log)
      : cfg_(cfg), steps_(steps), absent_log_(absent_log) {}

  void build() {
    if (cfg_.reset_communication) {
      steps_.push_back(plain_step(BootStep::Kind::nmt_reset, "NMT reset communication"));
      steps_.push_back(plain_step(BootStep::Kind::wait_boot_up, "wait for boot-up"));
    }
    identity_checks();
    if (cfg_.step_down) {
      // Torque 0 first (a drive that refuses the controlword still gets no torque), then disable
      // voltage: Switch on disabled from every state but Fault, without passing an enabled state.
      download(0x6071, 0, u16(0), "step down: target torque", 0);
      download(0x6040, 0, u16(0), "step down: controlword disable voltage", 0);
    }
    for (const PdoConfig& p : cfg_.pdos) pdo(p);
    for (const BootSdoWrite& w : cfg_.sdo_writes) {
      BootStep st;
      st.kind = BootStep::Kind::download;
      st.index = w.index;
      st.subindex = w.subindex;
      st.value = w.value;
      st.what = w.label + " " + obj(w.index, w.subindex) + " = " + std::to_string(w.shown);
      steps_.push_back(std::move(st));
    }
    sync_and_interpolation();
    download(0x1017, 0, u16(cfg_.heartbeat_producer_ms), "heartbeat producer time [ms]", cfg_.heartbeat_producer_ms);
    if (cfg_.master_node_id != 0) master_supervision();
    max_torque_and_mode();
    if (cfg_.start_node) steps_.push_back(plain_step(BootStep::Kind::nmt_start, "NMT start"));
  }

 private:
  std::size_t upload(std::uint16_t i, std::uint8_t s, std::string what) {
    BootStep st;
    st.kind = BootStep::Kind::upload;
    st.index = i;
    st.subindex = s;
    st.what = std::move(what) + " " + obj(i, s);
    steps_.push_back(std::move(st));
    return steps_.size() - 1;
  }
  void download(std::uint16_t i, std::uint8_t s, std::vector<std::uint8_t> v, const std::string& what,
                std::uint64_t shown) {
    BootStep st;
    st.kind = BootStep::Kind::download;
    st.index = i;
    st.subindex = s;
    st.value = std::move(v);
    st.what = what + " " + obj(i, s) + " = " +
              (shown > 0xFFFF ? hex(static_cast<std::uint32_t>(shown)) : std::to_string(shown));
    steps_.push_back(std::move(st));
  }
  // An optional object: with an EDS that lacks it not written (one log line); without an EDS
  // written, and skipped with a log line when the drive has no such object.
  bool absent(std::uint16_t i, std::uint8_t s) {
    if (!cfg_.eds_known || !cfg_.is_absent(i, s)) return false;
    absent_log_.push_back(obj(i, s) + " absent in " + cfg_.eds_name + ": not written");
    return true;
  }
  void optional_last(std::uint8_t skip_after = 0) {
    BootStep& st = steps_.back();
    if (cfg_.eds_known) return;
    st.missing = "the drive has no " + obj(st.index, st.subindex);
    st.skip_if_missing = true;
    st.skip_after = skip_after;
    st.skip_note = obj(st.index, st.subindex) + " absent on the drive: not written";
  }

  // 0x1000 and the 0x1018 identity the configuration expects.
  void identity_checks() {
    upload(0x1000, 0, "check device type");
    const ExpectedIdentity& id = cfg_.identity;
    const std::optional<std::uint32_t>* ids[4] = {&id.vendor_id, &id.product_code, &id.revision, &id.serial};
    const char* names[4] = {"check vendor id", "check product code", "check revision number", "check serial number"};
    for (std::uint8_t s = 1; s <= 4; ++s) {
      if (s > 1 && !ids[s - 1]->has_value()) continue;
      const std::size_t k = upload(0x1018, s, names[s - 1]);
      if (ids[s - 1]->has_value()) {
        steps_[k].check = true;
        steps_[k].check_value = **ids[s - 1];
      }
    }
  }

  // One PDO: disabled, its timers, its mapping, enabled, its transmission type.
  void pdo(const PdoConfig& p) {
    const std::string name =
        std::string(p.direction == PdoDirection::rpdo ? "RPDO" : "TPDO") + std::to_string(p.number);
    const std::uint32_t cob = p.effective_cob_id(cfg_.node_id);
    int cob_source = -1;
    if (cfg_.keep_cob_id_reserved_bits) {
      cob_source = static_cast<int>(upload(p.comm_index(), 1, "read " + name + " COB-ID (its bit 30 is kept)"));
    }
    download(p.comm_index(), 1, u32(cob | kCobIdInvalidBit), "disable " + name, cob | kCobIdInvalidBit);
    steps_.back().cob_source = cob_source;
    const bool sync_tpdo = p.direction == PdoDirection::tpdo && p.transmission_type >= 1 && p.transmission_type <= 240;
    if (sync_tpdo && cfg_.zero_sync_tpdo_timers) {
      if (!absent(p.comm_index(), 3)) {
        download(p.comm_index(), 3, u16(0), name + " inhibit time [100 us]", 0);
        optional_last();
      }
      if (!absent(p.comm_index(), 5)) {
        download(p.comm_index(), 5, u16(0), name + " event timer [ms]", 0);
        optional_last();
      }
    }
    download(p.mapping_index(), 0, u8(0), "clear " + name + " mapping", 0);
    for (std::uint8_t i = 0; i < p.mapping.count; ++i) {
      const std::uint32_t e = encode_map_entry(p.mapping.entries[i]);
      download(p.mapping_index(), static_cast<std::uint8_t>(i + 1), u32(e),
               name + " mapping entry " + std::to_string(i + 1), e);
    }
    download(p.mapping_index(), 0, u8(p.mapping.count), "set " + name + " mapping count", p.mapping.count);
    download(p.comm_index(), 1, u32(cob), "enable " + name, cob);
    steps_.back().cob_source = cob_source;
    download(p.comm_index(), 2, u8(p.transmission_type), name + " transmission type", p.transmission_type);
  }

  // 0x1019 SYNC counter, 0x1006 cycle period and 0x60C2 interpolation period.
  void sync_and_interpolation() {
    const bool no_1006 = (cfg_.sync_counter_overflow >= 2 || cfg_.cycle_period_us != 0) && absent(0x1006, 0);
    if (cfg_.sync_counter_overflow >= 2 && !absent(0x1019, 0)) {
      // 0x1019 may only be written while 0x1006 is 0 (CiA 301).
      if (!no_1006) download(0x1006, 0, u32(0), "communication cycle period [us] (0 while 0x1019 is written)", 0);
      download(0x1019, 0, u8(cfg_.sync_counter_overflow), "synchronous counter overflow value",
               cfg_.sync_counter_overflow);
    }
    if (cfg_.cycle_period_us != 0 && !no_1006) {
      download(0x1006, 0, u32(cfg_.cycle_period_us), "communication cycle period [us]", cfg_.cycle_period_us);
    }
    if (cfg_.write_interpolation_period) {
      if (const auto ip = interpolation_period_of_us(cfg_.cycle_period_us)) {
        if (!absent(0x60C2, 1)) {
          download(0x60C2, 1, u8(ip->value), "interpolation time period value", ip->value);
          optional_last();
        }
        if (!absent(0x60C2, 2)) {
          download(0x60C2, 2, u8(static_cast<std::uint8_t>(ip->index)), "interpolation time index", 0);
          steps_.back().what = "interpolation time index " + obj(0x60C2, 2) + " = " + std::to_string(ip->index);
          optional_last();
        }
      }
    }
  }

  // The drive's reaction to a dead master: 0x6007 and the heartbeat consumer 0x1016, both read back.
  void master_supervision() {
    const std::string hint =
        " (the drive would keep its last torque when the master dies; set "
        "canopen.require_heartbeat_consumer: false to accept such a drive)";
    const auto opt = static_cast<std::uint16_t>(cfg_.abort_connection_option);
    download(0x6007, 0, u16(opt), "abort connection option", opt);
    steps_.back().missing = "the drive has no abort connection option code 0x6007:00" + hint;
    steps_.back().skip_if_missing = !cfg_.require_heartbeat_consumer;
    steps_.back().skip_after = 1;
    std::size_t k = upload(0x6007, 0, "read back abort connection option");
    steps_[k].check = true;
    steps_[k].check_mask = 0xFFFF;
    steps_[k].check_value = opt;
    const std::uint32_t hb = (static_cast<std::uint32_t>(cfg_.master_node_id) << 16) | cfg_.heartbeat_consumer_ms;
    download(0x1016, 1, u32(hb), "heartbeat consumer (master node " + std::to_string(cfg_.master_node_id) + ", " +
                                     std::to_string(cfg_.heartbeat_consumer_ms) + " ms)", hb);
    steps_.back().missing = "the drive has no heartbeat consumer 0x1016:01" + hint;
    steps_.back().skip_if_missing = !cfg_.require_heartbeat_consumer;
    steps_.back().skip_after = 1;
    k = upload(0x1016, 1, "read back heartbeat consumer");
    steps_[k].check = true;
    steps_[k].check_value = hb;
  }

  // 0x6072 max torque and 0x6060 mode of operation, both read back.
  void max_torque_and_mode() {
    if (cfg_.max_torque_permille && !absent(0x6072, 0)) {
      const std::uint16_t mt = *cfg_.max_torque_permille;
      download(0x6072, 0, u16(mt), "max torque [per mille]", mt);
      optional_last(1);
      const std::size_t k = upload(0x6072, 0, "read back max torque");
      steps_[k].check = true;
      steps_[k].check_at_least = true;
      steps_[k].check_mask = 0xFFFF;
      steps_[k].check_value = mt;
    }
    if (cfg_.set_mode) {
      download(0x6060, 0, u8(static_cast<std::uint8_t>(cfg_.mode_of_operation)), "set mode of operation",
               static_cast<std::uint64_t>(static_cast<std::uint8_t>(cfg_.mode_of_operation)));
      // show the signed value in the text
      steps_.back().what = "set mode of operation " + obj(0x6060, 0) + " = " + std::to_string(cfg_.mode_of_operation);
      const std::size_t k = upload(0x6061, 0, "check mode of operation display");
      steps_[k].check = true;
      steps_[k].check_mask = 0xFF;
      steps_[k].check_value = static_cast<std::uint8_t>(cfg_.mode_of_operation);
    }
  }

  const BootConfig& cfg_;
  std::vector<BootStep>& steps_;
  std::vector<std::string>& absent_log_;
};

}  // namespace

void BootSequence::build_steps() {
  steps_.clear();
  StepBuilder(cfg_, steps_, absent_log_).build();
}

void BootSequence::queue(const can::CanFrame& f) { tx_.push_back(f); }

bool BootSequence::pop_tx(can::CanFrame& out) {
  if (tx_.empty()) return false;
  out = tx_.front();
  tx_.erase(tx_.begin());
  return true;
}

void BootSequence::start(std::int64_t now_ns) {
  absent_log_.clear();
  build_steps();
  log_ = absent_log_;
  read_.assign(steps_.size(), 0);
  tx_.clear();
  error_ = BootError{};
  step_ = 0;
  device_type_ = 0;
  status_ = Status::running;
  sdo_.set_timeout_ns(cfg_.sdo.timeout_ns);
  begin_step(now_ns);
}

std::int64_t BootSequence::deadline_ns() const {
  if (status_ != Status::running || step_ >= steps_.size()) return 0;
  if (steps_[step_].kind == BootStep::Kind::wait_boot_up) return bootup_deadline_ns_;
  return sdo_.deadline_ns();
}

void BootSequence::fail(std::string reason, const SdoError& sdo) {
  status_ = Status::failed;
  error_.step = step_;
  error_.step_what = step_ < steps_.size() ? steps_[step_].what : std::string("?");
  error_.sdo = sdo;
  error_.reason = std::move(reason);
}

void BootSequence::begin_step(std::int64_t now_ns) {
  if (step_ >= steps_.size()) {
    status_ = Status::done;
    return;
  }
  BootStep& st = steps_[step_];
  can::CanFrame f;
  switch (st.kind) {
    case BootStep::Kind::nmt_reset:
      queue(encode_nmt(NmtCommand::reset_communication, cfg_.node_id));
      log_.push_back("NMT reset communication -> node " + std::to_string(cfg_.node_id));
      step_done(now_ns);
      return;
    case BootStep::Kind::wait_boot_up:
      bootup_deadline_ns_ = now_ns + cfg_.bootup_timeout_ns;
      return;
    case BootStep::Kind::nmt_start:
      queue(encode_nmt(NmtCommand::start, cfg_.node_id));
      log_.push_back("NMT start -> node " + std::to_string(cfg_.node_id));
      step_done(now_ns);
      return;
    case BootStep::Kind::upload:
      attempt_ = 0;
      sdo_.start_upload(st.index, st.subindex, now_ns);
      break;
    case BootStep::Kind::download:
      attempt_ = 0;
      if (st.cob_source >= 0 && !st.value.empty()) {
        // Bit 30 as the drive has it; the configured identifier and bit 31 as the step needs them.
        const std::uint32_t base = static_cast<std::uint32_t>(from_le(st.value)) & ~kCobIdNoRtrBit;
        const std::uint32_t v = base | (read_[static_cast<std::size_t>(st.cob_source)] & kCobIdNoRtrBit);
        const auto b = to_le(v);
        st.value.assign(b.begin(), b.end());
        st.what = st.what.substr(0, st.what.rfind(" = ") + 3) + hex(v);
        st.cob_source = -1;
      }
      sdo_.start_download(st.index, st.subindex, st.value, now_ns);
      break;
  }
  while (sdo_.pop_tx(f)) queue(f);
}

void BootSequence::step_done(std::int64_t now_ns) {
  ++step_;
  begin_step(now_ns);
}

bool BootSequence::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  if (status_ != Status::running || step_ >= steps_.size()) return false;
  BootStep& st = steps_[step_];
  if (!f.extended && !f.error && f.id == heartbeat_cob_id(cfg_.node_id)) {
    const auto hb = decode_heartbeat(f);
    if (st.kind == BootStep::Kind::wait_boot_up) {
      if (hb && hb->state == NmtState::boot_up) {
        log_.push_back("boot-up node " + std::to_string(cfg_.node_id));
        step_done(now_ns);
      }
      return true;
    }
    if (hb && hb->state == NmtState::boot_up) {
      sdo_.cancel(SdoAbort::general);
      can::CanFrame t;
      while (sdo_.pop_tx(t)) {
      }
      fail("unexpected boot-up: the node rebooted during the boot sequence");
    }
    return true;
  }
  if (st.kind != BootStep::Kind::upload && st.kind != BootStep::Kind::download) return false;
  if (!sdo_.on_frame(f, now_ns)) return false;
  can::CanFrame t;
  while (sdo_.pop_tx(t)) queue(t);
  if (sdo_.status() != SdoClient::Status::busy) poll(now_ns);
  return true;
}

void BootSequence::poll(std::int64_t now_ns) {
  if (status_ != Status::running || step_ >= steps_.size()) return;
  BootStep& st = steps_[step_];
  if (st.kind == BootStep::Kind::wait_boot_up) {
    if (now_ns >= bootup_deadline_ns_) {
      fail("no boot-up (0x" + hex(heartbeat_cob_id(cfg_.node_id), 3).substr(2) + " 00) within " +
           std::to_string(cfg_.bootup_timeout_ns / 1'000'000) + " ms");
    }
    return;
  }
  if (st.kind != BootStep::Kind::upload && st.kind != BootStep::Kind::download) return;
  sdo_.poll(now_ns);
  can::CanFrame t;
  while (sdo_.pop_tx(t)) queue(t);
  if (sdo_.status() == SdoClient::Status::busy) return;
  const bool upload = st.kind == BootStep::Kind::upload;
  if (sdo_.status() == SdoClient::Status::failed) {
    on_sdo_failed(st, now_ns);
    return;
  }
  // Done
  const auto d = sdo_.data();
  if (upload) {
    log_.push_back(describe_sdo_result(true, st.index, st.subindex, d, SdoError{}));
    if (!check_upload(st, d)) return;
  } else {
    log_.push_back(describe_sdo_result(false, st.index, st.subindex, st.value, SdoError{}));
  }
  step_done(now_ns);
}

void BootSequence::on_sdo_failed(const BootStep& st, std::int64_t now_ns) {
  const bool upload = st.kind == BootStep::Kind::upload;
  can::CanFrame t;
  const SdoError e = sdo_.error();
  const bool timed_out = e.code == SdoAbort::timeout && e.local;
  const std::string timeout_text =
      "timeout: no answer within " + std::to_string(cfg_.sdo.timeout_ns / 1'000'000) + " ms";
  // An optional object the drive lacks gets its one skip line below, not an abort line as well.
  const bool skipped_quietly = st.skip_if_missing && !st.skip_note.empty() && !st.missing.empty() &&
                               is_missing_object(e);
  if (!skipped_quietly)
    log_.push_back(describe_sdo_result(upload, st.index, st.subindex, st.value, e) +
                 (timed_out ? "; " + timeout_text + ", attempt " + std::to_string(attempt_ + 1) + " of " +
                                  std::to_string(cfg_.sdo.retries + 1)
                            : std::string{}));
  if (timed_out && attempt_ < cfg_.sdo.retries) {
    ++attempt_;
    if (upload) {
      sdo_.start_upload(st.index, st.subindex, now_ns);
    } else {
      sdo_.start_download(st.index, st.subindex, st.value, now_ns);
    }
    while (sdo_.pop_tx(t)) queue(t);
    return;
  }
  if (!st.missing.empty() && is_missing_object(e)) {
    if (st.skip_if_missing) {
      if (!st.skip_note.empty()) {
        log_.push_back(st.skip_note + " (abort " + hex(static_cast<std::uint32_t>(e.code)) + ")");
      } else {
        log_.push_back("accepted: " + st.missing.substr(0, st.missing.find(" (")) +
                       " (canopen.require_heartbeat_consumer is false)");
      }
      step_ += st.skip_after;
      step_done(now_ns);
      return;
    }
    fail(st.missing, e);
    return;
  }
  fail(timed_out ? "timeout: no answer after " + std::to_string(attempt_ + 1) + " attempt(s) of " +
                       std::to_string(cfg_.sdo.timeout_ns / 1'000'000) + " ms"
                 : std::string{},
       e);
}

bool BootSequence::check_upload(const BootStep& st, std::span<const std::uint8_t> d) {
  const auto v = static_cast<std::uint32_t>(from_le(d));
  if (step_ < read_.size()) read_[step_] = v;
  if (st.check_at_least) {
    if ((v & st.check_mask) < st.check_value) {
      fail("read back " + std::to_string(v & st.check_mask) + " after writing " + std::to_string(st.check_value) +
           ": the drive limits " + obj(st.index, st.subindex) + " below the configured value");
      return false;
    }
  } else if (st.index == 0x1000 && st.subindex == 0) {
    device_type_ = v;
    if (d.size() != 4) {
      fail("device type has " + std::to_string(d.size()) + " bytes, expected 4");
      return false;
    }
    if ((v & 0xFFFFu) != cfg_.device_profile) {
      fail("device type " + hex(v) + " is not a " +
           (cfg_.device_profile == kDeviceProfile404 ? std::string("CiA 404 measuring device")
                                                     : "CiA " + std::to_string(cfg_.device_profile) + " drive") +
           " (profile " + std::to_string(v & 0xFFFFu) + ", expected " + std::to_string(cfg_.device_profile) + ")");
      return false;
    }
    if (cfg_.expected_device_type && v != *cfg_.expected_device_type) {
      fail("device type " + hex(v) + ", expected " + hex(*cfg_.expected_device_type));
      return false;
    }
  } else if (st.check && (v & st.check_mask) != st.check_value) {
    if (st.index == 0x6061) {
      fail("mode of operation display is " + std::to_string(static_cast<std::int8_t>(v & 0xFFu)) +
           " after writing " + std::to_string(cfg_.mode_of_operation) + " to 0x6060");
    } else if (st.index == 0x6007 || st.index == 0x1016) {
      fail("read back " + hex(v & st.check_mask) + ", written " + hex(st.check_value));
    } else {
      fail("read " + hex(v) + ", expected " + hex(st.check_value));
    }
    return false;
  }
  return true;
}

BootResult run_boot_non_rt(FrameIo& io, const BootConfig& cfg, const std::function<void(const std::string&)>& log,
                           const FrameSink& other) {
  BootSequence seq(cfg);
  seq.start(io.now_ns());
  std::size_t logged = 0;
  BootResult r;
  const auto flush_log = [&] {
    for (; logged < seq.log().size(); ++logged) {
      if (log) log(seq.log()[logged]);
    }
  };
  while (true) {
    can::CanFrame tx;
    bool send_failed = false;
    while (seq.pop_tx(tx)) {
      if (!io.send(tx)) {
        send_failed = true;
        break;
      }
    }
    flush_log();
    if (send_failed) {
      r.ok = false;
      r.error.step = seq.current_step();
      r.error.step_what = seq.current_step() < seq.steps().size() ? seq.steps()[seq.current_step()].what : "";
      r.error.reason = "send failed: " + io.last_error();
      r.log = seq.log();
      return r;
    }
    if (seq.status() != BootSequence::Status::running) break;
    can::CanFrame rx;
    if (io.receive(rx, seq.deadline_ns())) {
      if (!seq.on_frame(rx, io.now_ns()) && other) other(rx);
    } else {
      seq.poll(io.now_ns());
    }
  }
  flush_log();
  r.ok = seq.status() == BootSequence::Status::done;
  r.error = seq.error();
  r.log = seq.log();
  r.device_type = seq.device_type();
  return r;
}

}  // namespace hdtorque::canopen
