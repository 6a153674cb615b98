#include "vcan_sim/vdrive/virtual_drive.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

#include "common/config_node.h"
#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/eds.h"
#include "drivers/canopen/eds_dictionary.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/pdo.h"
#include "drivers/canopen/sdo.h"
#include "drivers/cia402/cia402.h"

namespace hdtorque::vdrive {

using canopen::Access;
using canopen::DataType;
using canopen::OdEntry;
using canopen::SdoAbort;

namespace {

constexpr std::uint16_t kObjDeviceType = 0x1000;
constexpr std::uint16_t kObjErrorRegister = 0x1001;
constexpr std::uint16_t kObjErrorField = 0x1003;
constexpr std::uint16_t kObjSyncCobId = 0x1005;
constexpr std::uint16_t kObjCyclePeriod = 0x1006;
constexpr std::uint16_t kObjDeviceName = 0x1008;
constexpr std::uint16_t kObjHwVersion = 0x1009;
constexpr std::uint16_t kObjSwVersion = 0x100A;
constexpr std::uint16_t kObjEmcyCobId = 0x1014;
constexpr std::uint16_t kObjHeartbeatConsumer = 0x1016;
constexpr std::uint16_t kObjAbortConnection = 0x6007;
constexpr std::uint16_t kObjHeartbeat = 0x1017;
constexpr std::uint16_t kObjIdentity = 0x1018;
constexpr std::uint16_t kObjSyncCounterOverflow = 0x1019;

std::int64_t clamp_i64(double v, double lo, double hi) {
  if (!std::isfinite(v)) return 0;
  return static_cast<std::int64_t>(std::llround(std::clamp(v, lo, hi)));
}

// Stores v (rounded) in a numeric entry, clamped to the range of its data type.
void set_clamped(OdEntry& e, double v) {
  const std::size_t bits = 8 * canopen::data_type_size(e.type);
  if (bits == 0 || bits > 32) {
    e.set_raw(static_cast<std::uint64_t>(clamp_i64(v, -2147483648.0, 2147483647.0)));
    return;
  }
  const double span = static_cast<double>(std::uint64_t{1} << bits);
  if (canopen::data_type_is_signed(e.type)) {
    e.set_raw(static_cast<std::uint64_t>(clamp_i64(v, -span / 2.0, span / 2.0 - 1.0)));
  } else {
    e.set_raw(static_cast<std::uint64_t>(clamp_i64(v, 0.0, span - 1.0)));
  }
}

bool parse_number(const std::string& s, std::int64_t& out) {
  try {
    std::size_t pos = 0;
    const long long v = std::stoll(s, &pos, 0);
    if (pos != s.size()) return false;
    out = v;
    return true;
  } catch (...) {
    return false;
  }
}

bool parse_double(const std::string& s, double& out) {
  try {
    std::size_t pos = 0;
    out = std::stod(s, &pos);
    return pos == s.size() && std::isfinite(out);
  } catch (...) {
    return false;
  }
}

}  // namespace

void add_standard_objects(canopen::ObjectDictionary& od, const VdriveConfig& cfg) {
  // CiA 301 communication profile.
  od.add_var(kObjDeviceType, 0, "Device type", DataType::unsigned32, Access::constant, kDeviceType);
  od.add_var(kObjErrorRegister, 0, "Error register", DataType::unsigned8, Access::read_only, 0, true);
  od.add_var(kObjErrorField, 0, "Pre-defined error field: number of errors", DataType::unsigned8,
             Access::read_write, 0);
  for (std::uint8_t i = 1; i <= 8; ++i)
    od.add_var(kObjErrorField, i, "Pre-defined error field: error " + std::to_string(i), DataType::unsigned32,
               Access::read_only, 0);
  od.add_var(kObjSyncCobId, 0, "COB-ID SYNC", DataType::unsigned32, Access::read_write, canopen::kCobSync);
  od.add_var(kObjCyclePeriod, 0, "Communication cycle period (us)", DataType::unsigned32, Access::read_write,
             static_cast<std::uint64_t>(std::llround(cfg.period_s * 1e6)));
  od.add_string(kObjDeviceName, 0, "Manufacturer device name", cfg.device_name);
  od.add_string(kObjHwVersion, 0, "Manufacturer hardware version", cfg.hardware_version);
  od.add_string(kObjSwVersion, 0, "Manufacturer software version", cfg.software_version);
  od.add_var(kObjEmcyCobId, 0, "COB-ID EMCY", DataType::unsigned32, Access::read_only,
             canopen::emcy_cob_id(cfg.node_id));
  // One heartbeat consumer: bits 16..22 node id, bits 0..15 consumer time (ms); 0 = not used.
  od.add_var(kObjHeartbeatConsumer, 0, "Consumer heartbeat time: highest sub-index", DataType::unsigned8,
             Access::constant, 1);
  od.add_var(kObjHeartbeatConsumer, 1, "Consumer heartbeat time", DataType::unsigned32, Access::read_write, 0);
  od.add_var(kObjHeartbeat, 0, "Producer heartbeat time (ms)", DataType::unsigned16, Access::read_write,
             cfg.heartbeat_ms);
  od.add_var(kObjIdentity, 0, "Identity object: highest sub-index", DataType::unsigned8, Access::constant, 4);
  od.add_var(kObjIdentity, 1, "Vendor-ID", DataType::unsigned32, Access::read_only, cfg.vendor_id);
  od.add_var(kObjIdentity, 2, "Product code", DataType::unsigned32, Access::read_only, cfg.product_code);
  od.add_var(kObjIdentity, 3, "Revision number", DataType::unsigned32, Access::read_only, cfg.revision);
  od.add_var(kObjIdentity, 4, "Serial number", DataType::unsigned32, Access::read_only, cfg.serial);
  // 0 = SYNC without data; 2..240 = SYNC carries a counter 1..value (writable only while 0x1006 = 0).
  od.add_var(kObjSyncCounterOverflow, 0, "Synchronous counter overflow value", DataType::unsigned8,
             Access::read_write, 0);

  // Manufacturer: output torque sensor, 0.01 Nm.
  od.add_var(kObjSensorTorque, 0, "Output torque sensor (0.01 Nm)", DataType::integer16, Access::read_only, 0, true);
  // Manufacturer: counter byte of the SYNC on which the process data were sampled (0 = plain SYNC).
  od.add_var(kObjSampleSyncCounter, 0, "SYNC counter of the sample", DataType::unsigned8, Access::read_only, 0,
             true);

  // CiA 402 drive profile.
  od.add_var(cia402::kObjErrorCode, 0, "Error code", DataType::unsigned16, Access::read_only, 0, true);
  // Reaction on heartbeat consumer timeout, NMT stopped, reset communication / application:
  // 0 no action, 1 fault, 2 disable voltage, 3 quick stop.
  od.add_var(kObjAbortConnection, 0, "Abort connection option code", DataType::integer16, Access::read_write,
             static_cast<std::uint16_t>(cfg.abort_connection_option));
  od.set_limits_signed(kObjAbortConnection, 0, 0, 3);
  od.add_var(cia402::kObjControlword, 0, "Controlword", DataType::unsigned16, Access::read_write, 0, true);
  od.add_var(cia402::kObjStatusword, 0, "Statusword", DataType::unsigned16, Access::read_only, 0, true);
  od.add_var(cia402::kObjQuickStopOptionCode, 0, "Quick stop option code", DataType::integer16,
             Access::read_write, static_cast<std::uint16_t>(cfg.quick_stop_option_code));
  od.set_limits_signed(cia402::kObjQuickStopOptionCode, 0, 0, 8);
  od.add_var(cia402::kObjModesOfOperation, 0, "Modes of operation", DataType::integer8, Access::read_write, 0, true);
  od.add_var(cia402::kObjModesOfOperationDisplay, 0, "Modes of operation display", DataType::integer8,
             Access::read_only, 0, true);
  od.add_var(cia402::kObjPositionActualValue, 0, "Position actual value (counts)", DataType::integer32,
             Access::read_only, 0, true);
  od.add_var(cia402::kObjVelocityActualValue, 0, "Velocity actual value (counts/s)", DataType::integer32,
             Access::read_only, 0, true);
  od.add_var(cia402::kObjTargetTorque, 0, "Target torque (per mille of rated torque)", DataType::integer16,
             Access::read_write, 0, true);
  od.add_var(cia402::kObjMaxTorque, 0, "Max torque (per mille of rated torque)", DataType::unsigned16,
             Access::read_write, cfg.max_torque_permille, true);
  od.add_var(cia402::kObjRatedTorque, 0, "Motor rated torque (mNm)", DataType::unsigned32, Access::read_write,
             static_cast<std::uint64_t>(std::llround(cfg.rated_torque_nm * 1000.0)));
  od.set_limits_unsigned(cia402::kObjRatedTorque, 0, 1, 4000000000ULL);
  od.add_var(cia402::kObjTorqueActualValue, 0, "Torque actual value (per mille of rated torque)",
             DataType::integer16, Access::read_only, 0, true);
  // Interpolation time period: value x 10^index s, written by the master from its cycle (stored only).
  od.add_var(0x60C2, 0, "Interpolation time period: highest sub-index", DataType::unsigned8, Access::constant, 2);
  od.add_var(0x60C2, 1, "Interpolation time period value", DataType::unsigned8, Access::read_write, 1);
  od.add_var(0x60C2, 2, "Interpolation time index", DataType::integer8, Access::read_write,
             static_cast<std::uint8_t>(std::int8_t{-3}));
  od.add_var(cia402::kObjSupportedDriveModes, 0, "Supported drive modes", DataType::unsigned32, Access::read_only,
             1u << (cia402::kModeCst - 1));  // bit 9: cyclic synchronous torque
}

VirtualDrive::VirtualDrive(const VdriveConfig& cfg)
    : cfg_(cfg),
      nmt_(cfg.node_id),
      sm_(cia402::DeviceStateMachine::Config{cfg.quick_stop_option_code, true}),
      plant_(cfg.plant, cfg.seed) {
  tx_.reserve(256);
  fault_done_.assign(cfg_.faults.size(), false);
  build_od();
}

void VirtualDrive::build_od() {
  if (!cfg_.eds_path.empty()) {
    build_od_from_eds();
  } else {
    add_standard_objects(od_, cfg_);
    pdos_ = std::make_unique<canopen::DevicePdos>(od_, cfg_.node_id);
    canopen::PdoConfig r1;
    r1.direction = canopen::PdoDirection::rpdo;
    r1.number = 1;
    r1.mapping.add(cia402::kObjControlword, 0, 16);
    r1.mapping.add(cia402::kObjTargetTorque, 0, 16);
    pdos_->add(r1);
    canopen::PdoConfig r2;
    r2.direction = canopen::PdoDirection::rpdo;
    r2.number = 2;
    pdos_->add(r2);
    canopen::PdoConfig t1;
    t1.direction = canopen::PdoDirection::tpdo;
    t1.number = 1;
    t1.mapping.add(cia402::kObjStatusword, 0, 16);
    t1.mapping.add(kObjSensorTorque, 0, 16);
    t1.mapping.add(cia402::kObjPositionActualValue, 0, 32);
    pdos_->add(t1);
    canopen::PdoConfig t2;
    t2.direction = canopen::PdoDirection::tpdo;
    t2.number = 2;
    pdos_->add(t2);
  }
  sdo_ = std::make_unique<canopen::SdoServer>(od_, cfg_.node_id);

  e_controlword_ = od_.find(cia402::kObjControlword, 0);
  e_statusword_ = od_.find(cia402::kObjStatusword, 0);
  e_target_torque_ = od_.find(cia402::kObjTargetTorque, 0);
  e_max_torque_ = od_.find(cia402::kObjMaxTorque, 0);
  e_rated_torque_ = od_.find(cia402::kObjRatedTorque, 0);
  e_position_ = od_.find(cia402::kObjPositionActualValue, 0);
  e_velocity_ = od_.find(cia402::kObjVelocityActualValue, 0);
  e_torque_actual_ = od_.find(cia402::kObjTorqueActualValue, 0);
  e_sensor_ = od_.find(kObjSensorTorque, 0);
  e_error_code_ = od_.find(cia402::kObjErrorCode, 0);
  e_error_register_ = od_.find(kObjErrorRegister, 0);
  e_mode_ = od_.find(cia402::kObjModesOfOperation, 0);
  e_mode_display_ = od_.find(cia402::kObjModesOfOperationDisplay, 0);
  e_cycle_period_ = od_.find(kObjCyclePeriod, 0);
  e_sync_overflow_ = od_.find(kObjSyncCounterOverflow, 0);
  e_sample_counter_ = od_.find(kObjSampleSyncCounter, 0);

  bind_profile();

  // Hooks: side effects of SDO writes (on the entries the dictionary has).
  if (e_controlword_ != nullptr)
    e_controlword_->after_write = [this](OdEntry& e) { apply_controlword(static_cast<std::uint16_t>(e.raw)); };
  if (e_mode_ != nullptr) {
    e_mode_->on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      return static_cast<std::int8_t>(raw & 0xFF) == cia402::kModeCst ? SdoAbort::none : SdoAbort::value_range;
    };
    e_mode_->after_write = [this](OdEntry& e) {
      if (e_mode_display_ != nullptr) e_mode_display_->set_raw(e.raw);
    };
  }
  e_abort_connection_ = od_.find(kObjAbortConnection, 0);
  e_hb_consumer_ = od_.find(kObjHeartbeatConsumer, 1);
  if (e_hb_consumer_ != nullptr)
    e_hb_consumer_->after_write = [this](OdEntry&) { hb_consumer_armed_ = false; };  // starts on the next heartbeat
  if (OdEntry* hb = od_.find(kObjHeartbeat, 0)) {
    hb->after_write = [this](OdEntry& e) { nmt_.set_heartbeat_period_ms(static_cast<std::uint16_t>(e.raw), now_ns_); };
  }
  if (OdEntry* ef = od_.find(kObjErrorField, 0)) {
    ef->on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      return raw == 0 ? SdoAbort::none : SdoAbort::value_range;  // only 0 (clear) may be written
    };
    ef->after_write = [this](OdEntry&) {
      for (std::uint8_t i = 1; i <= 8; ++i)
        if (OdEntry* e = od_.find(kObjErrorField, i)) e->set_raw(0);
    };
  }
  if (OdEntry* sc = od_.find(kObjSyncCobId, 0)) {
    sc->on_write = [](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      // This device consumes SYNC on 0x080 only and never produces it.
      return raw == canopen::kCobSync ? SdoAbort::none : SdoAbort::value_range;
    };
  }
  // CiA 301: 0x1019 may only be changed while the communication cycle period 0x1006 is 0;
  // 1 and 241..255 are reserved.
  if (e_sync_overflow_ != nullptr) {
    e_sync_overflow_->on_write = [this](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      if (e_cycle_period_ != nullptr && e_cycle_period_->raw != 0) return SdoAbort::data_transfer_state;
      return raw == 0 || (raw >= 2 && raw <= 240) ? SdoAbort::none : SdoAbort::value_range;
    };
    e_sync_overflow_->after_write = [this](OdEntry&) { sync_length_reported_ = false; };
  }
  if (OdEntry* qs = od_.find(cia402::kObjQuickStopOptionCode, 0)) {
    qs->after_write = [this](OdEntry& e) { sm_.set_quick_stop_option_code(static_cast<std::int16_t>(e.get_signed())); };
  }
}

void VirtualDrive::build_od_from_eds() {
  const canopen::EdsFile eds = canopen::parse_eds_file(cfg_.eds_path);
  canopen::EdsDictionary d = canopen::dictionary_from_eds_non_rt(eds, cfg_.node_id);
  od_ = std::move(d.od);
  eds_notes_ = std::move(d.skipped);
  // An identity the file leaves empty: [DeviceInfo] of the same file, the serial from the config.
  const auto info = eds.sections.find("DeviceInfo");
  auto fill = [&](std::uint8_t sub, const char* key, std::uint64_t fallback) {
    OdEntry* e = od_.find(kObjIdentity, sub);
    const canopen::EdsObject* o = eds.find(kObjIdentity, sub);
    if (e == nullptr || o == nullptr || !o->value().empty()) return;
    std::uint64_t v = fallback;
    if (key != nullptr && info != eds.sections.end()) {
      const auto k = info->second.find(key);
      if (k != info->second.end()) {
        if (const auto n = canopen::parse_eds_number(k->second, cfg_.node_id)) v = static_cast<std::uint64_t>(*n);
      }
    }
    e->set_raw(v);
    e->default_raw = e->raw;
  };
  fill(1, "vendornumber", cfg_.vendor_id);
  fill(2, "productnumber", cfg_.product_code);
  fill(3, "revisionnumber", cfg_.revision);
  fill(4, nullptr, cfg_.serial);
  const DriveProfile& p = cfg_.profile;
  if (p.device_type) {
    OdEntry* e = od_.find(kObjDeviceType, 0);
    if (e == nullptr) throw ConfigError(p.file, p.device_type_line, "device_type", cfg_.eds_path + " has no 0x1000");
    e->set_raw(*p.device_type);
    e->default_raw = e->raw;
  }
  pdos_ = std::make_unique<canopen::DevicePdos>(od_, cfg_.node_id);
  for (std::uint16_t n = 1; n <= 512; ++n) {
    if (od_.has_index(static_cast<std::uint16_t>(0x1400 + n - 1))) pdos_->attach(canopen::PdoDirection::rpdo, n);
  }
  for (std::uint16_t n = 1; n <= 512; ++n) {
    if (od_.has_index(static_cast<std::uint16_t>(0x1800 + n - 1))) pdos_->attach(canopen::PdoDirection::tpdo, n);
  }
  pdos_->set_sync_inhibit(p.tpdo_inhibit_sync);
}

void VirtualDrive::bind_profile() {
  const DriveProfile& p = cfg_.profile;
  // Without a profile file, errors name the EDS (the defaults do not fit it).
  const std::string file = p.file.empty() ? cfg_.eds_path : p.file;
  const std::string dict = cfg_.eds_path.empty() ? std::string("the built-in dictionary") : cfg_.eds_path;
  const std::string hint = p.file.empty() ? " (the default without --profile; give one that names the object)" : "";
  auto numeric = [&](const ObjectRef& r, const std::string& key, bool integer) -> OdEntry* {
    OdEntry* e = od_.find(r.index, r.subindex);
    if (e == nullptr) throw ConfigError(file, r.line, key, object_ref_text(r) + " is not in " + dict + hint);
    const std::size_t n = canopen::data_type_size(e->type);
    if (n == 0 || n > 4 || (integer && e->type == DataType::real32) || e->type == DataType::boolean)
      throw ConfigError(file, r.line, key,
                        object_ref_text(r) + " is " + canopen::data_type_name(e->type) +
                            ", not an integer of 8..32 bits");
    return e;
  };
  const bool current = p.rated_base == RatedBase::current;
  e_rated_torque_ = numeric(p.rated_object, current ? "rated_current.object" : "rated_torque.object", true);
  rated_nm_per_raw_ = p.rated_unit * (current ? p.torque_constant_nm_per_a : 1.0);
  gear_ = p.gear_ratio * p.gear_efficiency;
  const bool default_scaling = !current && p.rated_unit == 1e-3 && gear_ == 1.0;
  torque_per_pm_raw_ = default_scaling ? 1e-6 : 1e-3 * rated_nm_per_raw_ * gear_;
  clip_max_torque_ = p.max_torque_clip;
  e_position_ = numeric(p.position_object, "position.object", true);
  // The plant's angle is the motor's (its encoder); the output turns 1/ratio as far.
  const bool motor_side = p.position_side == PositionSide::motor;
  const std::int64_t cpr = p.position_counts_per_rev > 0 ? p.position_counts_per_rev : cfg_.plant.counts_per_rev;
  position_from_encoder_ = cpr == cfg_.plant.counts_per_rev && motor_side;
  position_counts_per_rad_ =
      static_cast<double>(cpr) / (motor_side ? 1.0 : p.gear_ratio) / (2.0 * std::numbers::pi);
  if (p.sensor_object) {
    e_sensor_ = numeric(*p.sensor_object, "sensor.object", true);
    sensor_from_profile_ = true;
    sensor_rng_.seed(cfg_.seed ^ 0x5E750Bull);
  }
}

double VirtualDrive::output_nm_per_permille() const {
  return e_rated_torque_ == nullptr ? 0.0 : static_cast<double>(e_rated_torque_->raw) * torque_per_pm_raw_;
}

void VirtualDrive::set_sensor_from_plant(double sensor_torque_nm) {
  last_sensor_nm_ = sensor_torque_nm;
  if (e_sensor_ == nullptr) return;
  if (cfg_.sensor_node.node_id != 0) {  // the sensor is wired to the amplifier node, not to the drive
    e_sensor_->set_raw(0);
    return;
  }
  if (!sensor_from_profile_) {
    e_sensor_->set_raw(static_cast<std::uint16_t>(clamp_i64(sensor_torque_nm * 100.0, -32768, 32767)));
    return;
  }
  const DriveProfile& p = cfg_.profile;
  double mv = p.sensor_offset_mv + p.sensor_mv_per_nm * sensor_torque_nm;
  if (p.sensor_noise_mv > 0.0) mv += p.sensor_noise_mv * sensor_noise_(sensor_rng_);
  set_clamped(*e_sensor_, mv);
}

void VirtualDrive::set_position_from_plant(const plant::PlantOutputs& o) {
  if (e_position_ == nullptr) return;
  if (position_from_encoder_) {
    e_position_->set_raw(static_cast<std::uint32_t>(o.encoder_counts));
    return;
  }
  const double c = std::floor(o.theta_m_rad * position_counts_per_rad_);
  // Wrapped to the object's width (two's complement), as a drive's position counter does.
  const double m = std::fmod(c, 4294967296.0);
  e_position_->set_raw(static_cast<std::uint64_t>(static_cast<std::int64_t>(m)));
}

double VirtualDrive::cycle_period_s() const {
  const auto us = e_cycle_period_ != nullptr ? e_cycle_period_->raw : 0;
  return us > 0 ? static_cast<double>(us) * 1e-6 : cfg_.period_s;
}

std::int64_t VirtualDrive::sync_timeout_ns() const {
  if (cfg_.sync_timeout_cycles <= 0.0) return 0;
  const double t = std::max(cfg_.sync_timeout_cycles * cycle_period_s(), cfg_.sync_timeout_min_s);
  return static_cast<std::int64_t>(t * 1e9);
}

void VirtualDrive::queue(const can::CanFrame& f) {
  if (silent_) return;
  tx_.push_back(f);
}

bool VirtualDrive::pop_tx(can::CanFrame& out) {
  if (tx_head_ >= tx_.size()) {
    tx_.clear();
    tx_head_ = 0;
    return false;
  }
  out = tx_[tx_head_++];
  return true;
}

void VirtualDrive::drain_nmt() {
  can::CanFrame f;
  while (nmt_.pop_tx(f)) queue(f);
}

void VirtualDrive::power_on(std::int64_t now_ns) {
  now_ns_ = now_ns;
  start_ns_ = now_ns;
  last_plant_ns_ = now_ns;
  reboot(now_ns, true);
  // Scripted faults due before any SYNC (at_sync: 0 or at_s: 0), e.g. an SDO that is never answered
  // during the master's start-up.
  run_scripted_faults(now_ns);
}

void VirtualDrive::reboot(std::int64_t now_ns, bool reset_application) {
  if (reset_application) {
    od_.reset_to_defaults();
    sm_.reset();
    sm_.init_done();
    const OdEntry* qs = od_.find(cia402::kObjQuickStopOptionCode, 0);
    sm_.set_quick_stop_option_code(qs != nullptr ? static_cast<std::int16_t>(qs->get_signed())
                                                 : cfg_.quick_stop_option_code);
    u_latched_nm_ = 0.0;
  } else {
    // Communication only: the application (state machine, 0x6040, 0x6071, applied torque) goes on.
    od_.reset_to_defaults(0x1000, 0x1FFF);
  }
  pdos_->refresh();
  sdo_->reset();
  hb_consumer_armed_ = false;
  pending_valid_.fill(false);
  syncs_without_rpdo_ = 0;
  supervising_sync_ = false;
  was_nmt_operational_ = false;
  delayed_tpdos_.clear();
  jittered_tpdos_.clear();
  sync_length_reported_ = false;
  nmt_.boot(now_ns);
  const OdEntry* hb = od_.find(kObjHeartbeat, 0);
  nmt_.set_heartbeat_period_ms(static_cast<std::uint16_t>(hb != nullptr ? hb->raw : 0), now_ns);
  ++boots_;
  set_position_from_plant(plant_.peek());
  update_inputs_from_plant();
  drain_nmt();
}

double VirtualDrive::commanded_torque_nm() const {
  // Not gated by the NMT state: out of Operational no new RPDO arrives, the last 0x6071 stays
  // applied (as on a real drive) unless 0x6007 reacts.
  if (!sm_.torque_allowed()) return 0.0;
  if (e_mode_ == nullptr || static_cast<std::int8_t>(e_mode_->raw & 0xFF) != cia402::kModeCst) return 0.0;
  if (e_target_torque_ == nullptr) return 0.0;
  double t_pm = static_cast<double>(e_target_torque_->get_signed());
  if (e_max_torque_ != nullptr && clip_max_torque_) {
    const double max_pm = static_cast<double>(e_max_torque_->raw);
    t_pm = std::clamp(t_pm, -max_pm, max_pm);
  }
  // ‰ × rated (built-in: mNm → Nm; profile: motor rated torque × gear ratio × efficiency).
  return t_pm * static_cast<double>(e_rated_torque_->raw) * torque_per_pm_raw_;
}

void VirtualDrive::apply_controlword(std::uint16_t cw) {
  const cia402::State before = sm_.state();
  sm_.on_controlword_from_rt(cw);
  if (sm_.quick_stop_active()) sm_.quick_stop_done();  // the torque is removed at once
  const cia402::State after = sm_.state();
  if (after != cia402::State::operation_enabled) u_latched_nm_ = 0.0;
  if (before != cia402::State::operation_enabled && after == cia402::State::operation_enabled) {
    // Supervision starts now.
    syncs_without_rpdo_ = 0;
    last_sync_ns_ = std::max(last_sync_ns_, now_ns_);
  }
  if (before == cia402::State::fault && after != cia402::State::fault) {
    if (e_error_code_ != nullptr) e_error_code_->set_raw(0);
    if (e_error_register_ != nullptr) e_error_register_->set_raw(0);
    send_emcy(canopen::kEmcyNoError);
  }
  update_inputs_from_plant();
}

void VirtualDrive::abort_connection(std::uint16_t code) {
  switch (e_abort_connection_ != nullptr ? e_abort_connection_->get_signed() : 0) {
    case 1:  // fault
      if (!sm_.fault()) raise_fault(code, canopen::kErrRegCommunication);
      break;
    case 2:  // disable voltage
      apply_controlword(0x0000);
      break;
    case 3:  // quick stop (0x605A decides the state afterwards; the torque is removed at once)
      apply_controlword(0x0002);
      break;
    default:  // 0: no action
      break;
  }
}

void VirtualDrive::send_emcy(std::uint16_t code, std::uint8_t manufacturer0) {
  canopen::EmcyMessage m;
  m.node = cfg_.node_id;
  m.code = code;
  m.error_register = e_error_register_ != nullptr ? static_cast<std::uint8_t>(e_error_register_->raw) : 0;
  m.manufacturer[0] = manufacturer0;
  queue(canopen::encode_emcy(m));
}

void VirtualDrive::raise_fault(std::uint16_t code, std::uint8_t bits) {
  u_latched_nm_ = 0.0;
  sm_.raise_fault(code);
  sm_.fault_reaction_done();
  if (e_error_code_ != nullptr) e_error_code_->set_raw(code);
  if (e_error_register_ != nullptr)
    e_error_register_->set_raw(e_error_register_->raw | canopen::kErrRegGeneric | bits);
  // 0x1003: newest first, as many as the dictionary has (8 built in).
  if (OdEntry* n = od_.find(kObjErrorField, 0)) {
    std::uint8_t cap = 0;
    while (cap < 254 && od_.find(kObjErrorField, static_cast<std::uint8_t>(cap + 1)) != nullptr) ++cap;
    for (std::uint8_t i = cap; i > 1; --i)
      od_.find(kObjErrorField, i)->set_raw(od_.find(kObjErrorField, static_cast<std::uint8_t>(i - 1))->raw);
    if (cap >= 1) od_.find(kObjErrorField, 1)->set_raw(code);
    n->set_raw(std::min<std::uint64_t>(n->raw + 1, cap));
  }
  update_inputs_from_plant();
  send_emcy(code);
}

void VirtualDrive::update_inputs_from_plant() {
  // 0x6064 is set where the encoder is sampled (SYNC, boot), so a stuck encoder stays stuck here too.
  const plant::PlantOutputs o = plant_.peek();
  if (e_velocity_ != nullptr) {
    const double cps = position_from_encoder_ ? o.omega_m_rad_s * static_cast<double>(cfg_.plant.counts_per_rev) /
                                                    (2.0 * std::numbers::pi)
                                              : o.omega_m_rad_s * position_counts_per_rad_;
    e_velocity_->set_raw(static_cast<std::uint64_t>(clamp_i64(cps, -2147483648.0, 2147483647.0)));
  }
  if (e_torque_actual_ != nullptr) {
    // Per mille of the rated value, at the output (gear 1/1 built in).
    const double rated = static_cast<double>(e_rated_torque_->raw) * rated_nm_per_raw_ * gear_;
    // Torque actual value: the command being applied now (after the plant's torque limit).
    const double lim = plant_.config().torque_limit_nm;
    const double applied = std::clamp(u_latched_nm_, -lim, lim);
    e_torque_actual_->set_raw(
        rated > 0.0 ? static_cast<std::uint64_t>(clamp_i64(applied / rated * 1000.0, -32768, 32767)) : 0);
  }
  if (e_statusword_ != nullptr) e_statusword_->set_raw(sm_.statusword());
}

void VirtualDrive::latch_rpdos() {
  bool applied = false;
  for (std::size_t i = 0; i < pending_rpdo_.size(); ++i) {
    if (!pending_valid_[i]) continue;
    pending_valid_[i] = false;
    const auto r = pdos_->apply_rpdo_from_rt(pending_rpdo_[i]);
    if (r == canopen::PdoRxResult::applied) applied = true;
    if (r == canopen::PdoRxResult::length_error) send_emcy(canopen::kEmcyPdoLength);
  }
  if (applied && e_controlword_ != nullptr) {
    const auto cw = static_cast<std::uint16_t>(e_controlword_->raw);
    apply_controlword(cw);
  }
  if (sm_.torque_allowed() && cfg_.rpdo_timeout_cycles != 0) {
    syncs_without_rpdo_ = applied ? 0 : syncs_without_rpdo_ + 1;
    if (syncs_without_rpdo_ >= cfg_.rpdo_timeout_cycles) {
      raise_fault(canopen::kEmcyRpdoTimeout, canopen::kErrRegCommunication);
      syncs_without_rpdo_ = 0;
    }
  } else {
    syncs_without_rpdo_ = 0;
  }
}

void VirtualDrive::advance_realtime(std::int64_t now_ns) {
  if (cfg_.time_mode != TimeMode::realtime) return;
  const std::int64_t dt = now_ns - last_plant_ns_;
  if (dt <= 0) return;
  plant_.advance(u_latched_nm_, std::min(static_cast<double>(dt) * 1e-9, 0.1));
  last_plant_ns_ = now_ns;
}

void VirtualDrive::on_sync(const can::CanFrame& f, std::int64_t now_ns) {
  // 1. Advance with the command latched at the previous SYNC.
  if (cfg_.time_mode == TimeMode::lockstep) {
    if (plant_running_) plant_.advance(u_latched_nm_, cycle_period_s());
    drive_time_ns_ += std::llround(cycle_period_s() * 1e9);
  } else {
    advance_realtime(now_ns);
    drive_time_ns_ = now_ns;
  }
  ++sync_count_;
  last_sync_ns_ = now_ns;
  // SYNC counter (0x1019 > 1: the SYNC carries one byte). A SYNC of the other length is still a SYNC;
  // CiA 301 asks for EMCY 0x8240 (reported once until the configuration or the length changes).
  const bool counter_expected = e_sync_overflow_ != nullptr && e_sync_overflow_->raw > 1;
  const std::uint8_t counter = f.len == 1 ? f.data[0] : 0;
  if (e_sample_counter_ != nullptr) e_sample_counter_->set_raw(counter_expected ? counter : 0);
  if (counter_expected != (f.len == 1)) {
    if (!sync_length_reported_ && nmt_.pdo_allowed()) {
      sync_length_reported_ = true;
      send_emcy(kEmcySyncLength);
    }
  } else {
    sync_length_reported_ = false;
  }
  supervising_sync_ = true;
  // 2. Latch the newest RPDO(s) as the command for the next period.
  if (nmt_.pdo_allowed()) latch_rpdos();
  u_latched_nm_ = commanded_torque_nm();
  // The plant's time starts at the first SYNC (or the first one in Operation enabled): that sample is
  // the one at t = 0, the next SYNC advances the plant by one period.
  if (!plant_running_ && (cfg_.plant_start == PlantStart::first_sync || sm_.torque_allowed())) plant_running_ = true;
  const double limit = plant_.config().torque_limit_nm;
  const std::int64_t target = e_target_torque_ != nullptr ? e_target_torque_->get_signed() : 0;
  const bool over_max = e_max_torque_ != nullptr && clip_max_torque_ &&
                        std::abs(static_cast<double>(target)) > static_cast<double>(e_max_torque_->raw);
  sm_.set_internal_limit(target != 0 && (std::abs(u_latched_nm_) >= limit || over_max));
  // 3. Sample and send.
  const plant::PlantOutputs o = plant_running_ ? plant_.sample() : plant_.peek();
  set_sensor_from_plant(o.sensor_torque_nm);
  update_inputs_from_plant();
  set_position_from_plant(o);
  if (nmt_.pdo_allowed()) {
    std::array<can::CanFrame, 8> out{};
    const std::size_t n = pdos_->on_sync_from_rt(out, drive_time_ns_);
    for (std::size_t i = 0; i < n; ++i) {
      if (tpdo_drop_remaining_ != 0) continue;
      if (tpdo_delay_cycles_ > 0) {
        delayed_tpdos_.emplace_back(sync_count_ + tpdo_delay_cycles_, out[i]);
      } else {
        queue_tpdo(out[i], now_ns);
      }
    }
    if (tpdo_drop_remaining_ > 0) --tpdo_drop_remaining_;
  }
  while (!delayed_tpdos_.empty() && delayed_tpdos_.front().first <= sync_count_) {
    queue_tpdo(delayed_tpdos_.front().second, now_ns);
    delayed_tpdos_.pop_front();
  }
  run_scripted_faults(now_ns);
}

double VirtualDrive::jitter_draw_s() {
  // splitmix64 stream seeded from the configured seed (deterministic per seed).
  auto next = [this]() {
    std::uint64_t z = (jitter_rng_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  constexpr double kScale = 1.0 / 9007199254740992.0;  // 2^-53
  const TpdoJitter& j = cfg_.tpdo_jitter;
  double d = j.mean_s;
  if (j.distribution == JitterDistribution::uniform) {
    d = j.mean_s + j.spread_s * (2.0 * static_cast<double>(next() >> 11) * kScale - 1.0);
  } else if (j.distribution == JitterDistribution::gaussian) {
    const double u1 = static_cast<double>((next() >> 11) + 1) * kScale;
    const double u2 = static_cast<double>(next() >> 11) * kScale;
    d = j.mean_s + j.spread_s * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  return std::clamp(d, 0.0, j.max_s);
}

void VirtualDrive::queue_tpdo(const can::CanFrame& f, std::int64_t now_ns) {
  if (cfg_.tpdo_jitter.distribution == JitterDistribution::none) {
    queue(f);
    return;
  }
  if (jitter_rng_ == 0) jitter_rng_ = cfg_.seed ^ 0x6A09E667F3BCC909ULL;
  const std::int64_t at =
      std::max<std::int64_t>(last_release_ns_, now_ns + static_cast<std::int64_t>(std::llround(jitter_draw_s() * 1e9)));
  last_release_ns_ = at;
  jittered_tpdos_.emplace_back(at, f);
  release_jittered(now_ns);
}

void VirtualDrive::release_jittered(std::int64_t now_ns) {
  while (!jittered_tpdos_.empty() && jittered_tpdos_.front().first <= now_ns) {
    queue(jittered_tpdos_.front().second);
    jittered_tpdos_.pop_front();
  }
}

std::int64_t VirtualDrive::next_tx_due_ns() const {
  return jittered_tpdos_.empty() ? INT64_MAX : jittered_tpdos_.front().first;
}

void VirtualDrive::run_scripted_faults(std::int64_t now_ns) {
  for (std::size_t i = 0; i < cfg_.faults.size(); ++i) {
    if (fault_done_[i]) continue;
    const auto& f = cfg_.faults[i];
    const bool due = (f.at_sync && sync_count_ >= *f.at_sync) || (f.at_s && plant_.state().time_s >= *f.at_s - 1e-12);
    if (!due) continue;
    fault_done_[i] = true;
    command(f.command, now_ns);
  }
}

void VirtualDrive::on_frame(const can::CanFrame& f, std::int64_t now_ns) {
  now_ns_ = now_ns;
  if (f.error || f.extended) return;
  if (cfg_.time_mode == TimeMode::realtime) advance_realtime(now_ns);
  const auto cls = canopen::classify(f);
  if (f.id == canopen::kCobNmt) {
    on_nmt(f, now_ns);
    return;
  }
  if (f.id == canopen::kCobSync && !f.rtr && f.len <= 1) {
    on_sync(f, now_ns);
    return;
  }
  if (f.id > canopen::kCobHeartbeatBase && f.id <= canopen::kCobHeartbeatBase + 0x7F) {
    on_heartbeat(f, now_ns);
    return;
  }
  if (f.id == canopen::sdo_rx_cob_id(cfg_.node_id)) {
    on_sdo_request(f, now_ns);
    return;
  }
  if (cls.kind == canopen::FrameKind::rpdo || pdos_->is_rpdo(f)) {
    if (!nmt_.pdo_allowed() || !pdos_->is_rpdo(f)) return;
    keep_rpdo(f);
  }
}

void VirtualDrive::on_nmt(const can::CanFrame& f, std::int64_t now_ns) {
  const auto action = nmt_.on_frame(f, now_ns);
  switch (action) {
    case canopen::NmtSlave::Action::reset_node:
      abort_connection(kEmcyCommunication);
      reboot(now_ns, true);
      break;
    case canopen::NmtSlave::Action::reset_communication:
      abort_connection(kEmcyCommunication);
      reboot(now_ns, false);
      break;
    case canopen::NmtSlave::Action::state_changed:
      // Pre-operational: no reaction (no PDOs, the last command stays); Stopped: 0x6007.
      if (nmt_.state() == canopen::NmtState::stopped) abort_connection(kEmcyCommunication);
      if (nmt_.state() != canopen::NmtState::operational) pending_valid_.fill(false);
      break;
    case canopen::NmtSlave::Action::none:
      break;
  }
  drain_nmt();
}

void VirtualDrive::on_heartbeat(const can::CanFrame& f, std::int64_t now_ns) {
  // Heartbeat consumer 0x1016:01: supervision starts with the first heartbeat of that node (a
  // boot-up message is none).
  const auto raw = e_hb_consumer_ != nullptr ? static_cast<std::uint32_t>(e_hb_consumer_->raw) : 0u;
  const std::uint32_t node = (raw >> 16) & 0x7Fu, ms = raw & 0xFFFFu;
  if (node != 0 && ms != 0 && f.id == canopen::kCobHeartbeatBase + node && f.len >= 1 && !f.rtr &&
      f.data[0] != 0x00) {
    hb_consumer_armed_ = true;
    hb_consumer_last_ns_ = now_ns;
  }
}

void VirtualDrive::on_sdo_request(const can::CanFrame& f, std::int64_t now_ns) {
  sdo_->set_enabled(nmt_.sdo_allowed());
  if (!nmt_.sdo_allowed()) return;
  if (sdo_fault_injected(f)) return;
  if (auto r = sdo_->on_frame(f, now_ns)) queue(*r);
}

bool VirtualDrive::sdo_fault_injected(const can::CanFrame& f) {
  if (!sdo_ignores_.empty()) {
    if (auto req = canopen::decode_sdo_request(f)) {
      if (req->type == canopen::SdoFrameType::initiate_download_request ||
          req->type == canopen::SdoFrameType::initiate_upload_request) {
        for (auto& ig : sdo_ignores_) {
          if (ig.remaining != 0 && ig.index == req->index && (ig.any_sub || ig.sub == req->subindex)) {
            if (ig.remaining > 0) --ig.remaining;
            ++sdo_ignored_;
            return true;  // no answer at all: the client's timeout runs
          }
        }
      }
    }
  }
  if (!sdo_aborts_.empty()) {
    if (auto req = canopen::decode_sdo_request(f)) {
      if (req->type == canopen::SdoFrameType::initiate_download_request ||
          req->type == canopen::SdoFrameType::initiate_upload_request) {
        for (const auto& a : sdo_aborts_) {
          if (a.index == req->index && (a.any_sub || a.sub == req->subindex)) {
            queue(canopen::encode_sdo_abort(cfg_.node_id, req->index, req->subindex, a.code, false));
            return true;
          }
        }
      }
    }
  }
  return false;
}

void VirtualDrive::keep_rpdo(const can::CanFrame& f) {
  // Keep the newest frame per COB-ID until the next SYNC.
  std::size_t slot = pending_rpdo_.size();
  for (std::size_t i = 0; i < pending_rpdo_.size(); ++i) {
    if (pending_valid_[i] && pending_rpdo_[i].id == f.id) {
      slot = i;
      break;
    }
  }
  if (slot == pending_rpdo_.size()) {
    for (std::size_t i = 0; i < pending_rpdo_.size(); ++i) {
      if (!pending_valid_[i]) {
        slot = i;
        break;
      }
    }
  }
  if (slot < pending_rpdo_.size()) {
    pending_rpdo_[slot] = f;
    pending_valid_[slot] = true;
  }
}

void VirtualDrive::poll(std::int64_t now_ns) {
  now_ns_ = now_ns;
  release_jittered(now_ns);
  if (cfg_.time_mode == TimeMode::realtime) {
    advance_realtime(now_ns);
    update_inputs_from_plant();
  }
  nmt_.poll(now_ns);
  drain_nmt();
  if (auto r = sdo_->poll(now_ns)) queue(*r);
  if (hb_consumer_armed_) {
    const std::int64_t ms = e_hb_consumer_ != nullptr ? static_cast<std::int64_t>(e_hb_consumer_->raw & 0xFFFFu) : 0;
    if (ms == 0) {
      hb_consumer_armed_ = false;
    } else if (now_ns - hb_consumer_last_ns_ > ms * 1'000'000) {
      // CiA 301 heartbeat event: EMCY 0x8130; CiA 402 0x6007 reaction. Armed again by the next one.
      hb_consumer_armed_ = false;
      ++hb_consumer_timeouts_;
      if (e_abort_connection_ == nullptr || e_abort_connection_->get_signed() != 1) send_emcy(canopen::kEmcyHeartbeat);
      abort_connection(canopen::kEmcyHeartbeat);
    }
  }
  // SYNC supervision while torque may be applied.
  if (sm_.torque_allowed()) {
    const std::int64_t bound = sync_timeout_ns();
    const std::int64_t since = now_ns - std::max(last_sync_ns_, start_ns_);
    if (bound > 0 && since > bound) raise_fault(canopen::kEmcySyncLost, canopen::kErrRegCommunication);
  }
  if (cfg_.time_mode == TimeMode::realtime) run_scripted_faults(now_ns);
}

std::string VirtualDrive::command(const std::string& text, std::int64_t now_ns) {
  std::istringstream is(text);
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  if (w.empty()) return "empty command";
  const std::string& c = w[0];
  auto on_off = [&](bool& out) {
    if (w.size() != 2 || (w[1] != "on" && w[1] != "off")) return false;
    out = w[1] == "on";
    return true;
  };
  if (c == "heartbeat") {
    bool on = true;
    if (!on_off(on)) return "usage: heartbeat on|off";
    nmt_.set_heartbeat_muted(!on);
    return "";
  }
  if (c == "silent") {
    bool on = false;
    if (!on_off(on)) return "usage: silent on|off";
    silent_ = on;
    if (on) {
      tx_.clear();
      tx_head_ = 0;
    }
    return "";
  }
  if (c == "reboot") {
    if (w.size() != 1) return "usage: reboot";
    reboot(now_ns, true);
    return "";
  }
  if (c == "fault") {
    std::int64_t code = 0;
    if (w.size() != 2 || !parse_number(w[1], code) || code < 1 || code > 0xFFFF)
      return "usage: fault CODE (EMCY error code 0x0001..0xFFFF)";
    raise_fault(static_cast<std::uint16_t>(code), 0);
    return "";
  }
  if (c == "tpdo") return tpdo_command(w);
  if (c == "sdo") return sdo_command(w);
  if (c == "plant") {
    double v = 0;
    if (w.size() != 3 || !parse_double(w[2], v)) return "usage: plant NAME VALUE";
    std::string err;
    if (!plant_.set_parameter_non_rt(w[1], v, &err)) return err;
    return "";
  }
  return "unknown command '" + c + "' (known: heartbeat, silent, reboot, fault, tpdo, sdo, plant)";
}

std::string VirtualDrive::tpdo_command(const std::vector<std::string>& w) {
  std::int64_t n = 0;
  if (w.size() == 2 && w[1] == "resume") {
    tpdo_drop_remaining_ = 0;
    tpdo_delay_cycles_ = 0;
    return "";
  }
  if (w.size() == 3 && w[1] == "drop") {
    if (w[2] == "all") {
      tpdo_drop_remaining_ = -1;
      return "";
    }
    if (parse_number(w[2], n) && n >= 0) {
      tpdo_drop_remaining_ = n;
      return "";
    }
  }
  if (w.size() == 3 && w[1] == "delay" && parse_number(w[2], n) && n >= 0 && n <= 1000) {
    tpdo_delay_cycles_ = static_cast<std::uint32_t>(n);
    return "";
  }
  return "usage: tpdo drop N|all, tpdo delay CYCLES, tpdo resume";
}

std::string VirtualDrive::sdo_command(const std::vector<std::string>& w) {
  if (w.size() == 3 && w[1] == "abort" && w[2] == "clear") {
    sdo_aborts_.clear();
    return "";
  }
  std::int64_t idx = 0, sub = 0, code = 0;
  const bool any = w.size() == 5 && w[3] == "*";
  if (w.size() == 5 && w[1] == "abort" && parse_number(w[2], idx) && idx >= 0 && idx <= 0xFFFF &&
      (any || (parse_number(w[3], sub) && sub >= 0 && sub <= 0xFF)) && parse_number(w[4], code) && code > 0 &&
      code <= 0xFFFFFFFFLL) {
    sdo_aborts_.push_back({static_cast<std::uint16_t>(idx), static_cast<std::uint8_t>(sub), any,
                           static_cast<std::uint32_t>(code)});
    return "";
  }
  if (w.size() == 2 && w[1] == "answer") {
    sdo_ignores_.clear();
    return "";
  }
  const bool any_ig = w.size() >= 4 && w[3] == "*";
  if ((w.size() == 4 || w.size() == 5) && w[1] == "ignore" && parse_number(w[2], idx) && idx >= 0 &&
      idx <= 0xFFFF && (any_ig || (parse_number(w[3], sub) && sub >= 0 && sub <= 0xFF))) {
    std::int64_t n = -1;  // all
    if (w.size() == 5 && w[4] != "all" && (!parse_number(w[4], n) || n < 1 || n > 1000000))
      return "usage: sdo ignore INDEX SUB|* [N|all] (N = 1..1000000 requests)";
    sdo_ignores_.push_back({static_cast<std::uint16_t>(idx), static_cast<std::uint8_t>(sub), any_ig, n});
    return "";
  }
  return "usage: sdo abort INDEX SUB|* CODE, sdo abort clear, sdo ignore INDEX SUB|* [N|all], sdo answer";
}

}  // namespace hdtorque::vdrive
