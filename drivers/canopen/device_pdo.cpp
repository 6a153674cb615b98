#include "drivers/canopen/device_pdo.h"

namespace hdtorque::canopen {

namespace {
// CiA 301 dummy-mapping objects 0x0001..0x0007 (sub 0): bit lengths.
unsigned dummy_bits(std::uint16_t index) {
  switch (index) {
    case 0x0001: return 1;
    case 0x0002: case 0x0005: return 8;
    case 0x0003: case 0x0006: return 16;
    case 0x0004: case 0x0007: return 32;
    default: return 0;
  }
}
}  // namespace

DevicePdos::DevicePdos(ObjectDictionary& od, std::uint8_t node_id) : od_(od), node_(node_id) {
  slots_.reserve(16);
}

DevicePdos::Slot* DevicePdos::find_slot(PdoDirection dir, std::uint16_t number) {
  for (auto& s : slots_) {
    if (s.cfg.direction == dir && s.cfg.number == number) return &s;
  }
  return nullptr;
}

bool DevicePdos::current(PdoDirection dir, std::uint16_t number, PdoConfig& out) const {
  for (const auto& s : slots_) {
    if (s.cfg.direction == dir && s.cfg.number == number) {
      out = s.cfg;
      return true;
    }
  }
  return false;
}

SdoAbort DevicePdos::check_mapping_count(const Slot& s, std::uint8_t count) const {
  if (count > kPdoMaxEntries || count > s.capacity) return SdoAbort::pdo_length;
  std::uint32_t total = 0;
  for (std::uint8_t i = 1; i <= count; ++i) {
    const OdEntry* me = od_.find(s.cfg.mapping_index(), i);
    if (me == nullptr) return SdoAbort::no_subindex;
    const PdoMapEntry m = decode_map_entry(static_cast<std::uint32_t>(me->raw));
    if (m.bits == 0) return SdoAbort::not_mappable;
    total += m.bits;
    if (m.subindex == 0 && dummy_bits(m.index) != 0) {
      if (s.cfg.direction == PdoDirection::tpdo || dummy_bits(m.index) != m.bits) return SdoAbort::not_mappable;
      continue;
    }
    const OdEntry* t = od_.find(m.index, m.subindex);
    if (t == nullptr) return SdoAbort::no_object;
    if (!t->pdo_mappable || t->bit_length() != m.bits) return SdoAbort::not_mappable;
    if (s.cfg.direction == PdoDirection::rpdo ? !access_writable(t->access) : !access_readable(t->access)) {
      return SdoAbort::not_mappable;
    }
  }
  if (total > 64) return SdoAbort::pdo_length;
  return SdoAbort::none;
}

void DevicePdos::reload(Slot& s) {
  const std::uint16_t ci = s.cfg.comm_index();
  const std::uint16_t mi = s.cfg.mapping_index();
  if (const OdEntry* c = od_.find(ci, 1)) {
    const auto v = static_cast<std::uint32_t>(c->raw);
    s.enabled = (v & kCobIdInvalidBit) == 0;
    s.cfg.cob_id = v & kCobIdMask11;
  }
  if (const OdEntry* t = od_.find(ci, 2)) s.cfg.transmission_type = static_cast<std::uint8_t>(t->raw);
  s.cfg.mapping = PdoMapping{};
  s.targets = {};
  s.mapping_ok = true;
  const OdEntry* cnt = od_.find(mi, 0);
  const std::uint8_t n = cnt != nullptr ? static_cast<std::uint8_t>(cnt->raw) : 0;
  if (n > kPdoMaxEntries || check_mapping_count(s, n) != SdoAbort::none) {
    s.mapping_ok = false;
    return;
  }
  for (std::uint8_t i = 1; i <= n; ++i) {
    const PdoMapEntry m = decode_map_entry(static_cast<std::uint32_t>(od_.find(mi, i)->raw));
    s.cfg.mapping.add(m.index, m.subindex, m.bits);
    s.targets[i - 1u] = (m.subindex == 0 && dummy_bits(m.index) != 0) ? nullptr : od_.find(m.index, m.subindex);
  }
  s.mapping_ok = s.cfg.mapping.valid();
  s.sync_count = 0;
  s.sent = false;
}

void DevicePdos::refresh() {
  for (auto& s : slots_) reload(s);
}

void DevicePdos::add(const PdoConfig& d) {
  const std::size_t slot_index = slots_.size();
  Slot slot;
  slot.cfg = d;
  slot.cfg.cob_id = d.effective_cob_id(node_);
  slots_.push_back(slot);
  const std::uint16_t ci = d.comm_index();
  const std::uint16_t mi = d.mapping_index();
  const bool tx = d.direction == PdoDirection::tpdo;
  const std::string what = std::string(tx ? "TPDO" : "RPDO") + std::to_string(d.number);

  od_.add_var(ci, 0, what + " communication parameter: highest sub-index", DataType::unsigned8, Access::constant, 2);
  const std::uint32_t cob = slot.cfg.cob_id;
  od_.add_var(ci, 1, what + " COB-ID", DataType::unsigned32, Access::read_write, cob);
  od_.add_var(ci, 2, what + " transmission type", DataType::unsigned8, Access::read_write, d.transmission_type);
  od_.add_var(mi, 0, what + " mapping: number of mapped objects", DataType::unsigned8, Access::read_write,
              d.mapping.count);
  for (std::uint8_t i = 1; i <= kPdoMaxEntries; ++i) {
    const std::uint32_t v = i <= d.mapping.count ? encode_map_entry(d.mapping.entries[i - 1u]) : 0u;
    od_.add_var(mi, i, what + " mapping entry " + std::to_string(i), DataType::unsigned32, Access::read_write, v);
  }
  install_hooks(slot_index);
  // Default state: enabled when something is mapped.
  if (d.mapping.count == 0) {
    OdEntry* e = od_.find(ci, 1);
    e->raw |= kCobIdInvalidBit;
    e->default_raw = e->raw;
  }
  reload(slots_[slot_index]);
}

bool DevicePdos::attach(PdoDirection dir, std::uint16_t number) {
  Slot slot;
  slot.cfg.direction = dir;
  slot.cfg.number = number;
  const std::uint16_t ci = slot.cfg.comm_index();
  const std::uint16_t mi = slot.cfg.mapping_index();
  if (od_.find(ci, 1) == nullptr || od_.find(mi, 0) == nullptr) return false;
  std::uint8_t cap = 0;
  while (cap < 64 && od_.find(mi, static_cast<std::uint8_t>(cap + 1)) != nullptr) ++cap;
  slot.capacity = cap;
  if (dir == PdoDirection::tpdo) slot.inhibit = od_.find(ci, 3);
  const std::size_t slot_index = slots_.size();
  slots_.push_back(slot);
  install_hooks(slot_index);
  reload(slots_[slot_index]);
  return true;
}

void DevicePdos::install_hooks(std::size_t slot_index) {
  const Slot& slot = slots_[slot_index];
  const std::uint16_t ci = slot.cfg.comm_index();
  const std::uint16_t mi = slot.cfg.mapping_index();
  const bool tx = slot.cfg.direction == PdoDirection::tpdo;
  OdEntry& c1 = *od_.find(ci, 1);
  c1.on_write = [this, slot_index](const OdEntry& e, std::uint64_t raw, std::span<const std::uint8_t>) {
    const auto v = static_cast<std::uint32_t>(raw);
    const auto old = static_cast<std::uint32_t>(e.raw);
    if ((v & kCobIdFrameBit) != 0) return SdoAbort::value_range;
    if ((v & 0x1FFFF800u) != 0) return SdoAbort::value_range;
    const bool was_valid = (old & kCobIdInvalidBit) == 0;
    if (was_valid && (v & 0x3FFFFFFFu) != (old & 0x3FFFFFFFu)) return SdoAbort::value_range;
    if ((v & kCobIdInvalidBit) == 0) {
      Slot& s = slots_[slot_index];
      const OdEntry* cnt = od_.find(s.cfg.mapping_index(), 0);
      const auto n = static_cast<std::uint8_t>(cnt != nullptr ? cnt->raw : 0);
      if (check_mapping_count(s, n) != SdoAbort::none) return SdoAbort::param_incompatible;
    }
    return SdoAbort::none;
  };
  c1.after_write = [this, slot_index](OdEntry&) { reload(slots_[slot_index]); };
  if (OdEntry* c2 = od_.find(ci, 2)) {
    c2->on_write = [tx](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
      if (raw <= 240 || raw >= 254) return SdoAbort::none;
      if (tx && raw >= 252) return SdoAbort::none;  // RTR-only types, accepted but never sent here
      return SdoAbort::value_range;
    };
    c2->after_write = [this, slot_index](OdEntry&) { reload(slots_[slot_index]); };
  }
  if (slot.inhibit != nullptr) {
    // CiA 301: the inhibit time may not be changed while the PDO is valid.
    slot.inhibit->on_write = [this, slot_index](const OdEntry&, std::uint64_t, std::span<const std::uint8_t>) {
      return slots_[slot_index].enabled ? SdoAbort::value_range : SdoAbort::none;
    };
    slot.inhibit->after_write = [this, slot_index](OdEntry&) { reload(slots_[slot_index]); };
  }
  OdEntry& m0 = *od_.find(mi, 0);
  m0.on_write = [this, slot_index](const OdEntry&, std::uint64_t raw, std::span<const std::uint8_t>) {
    Slot& s = slots_[slot_index];
    if (s.enabled) return SdoAbort::data_transfer_state;
    return check_mapping_count(s, static_cast<std::uint8_t>(raw));
  };
  m0.after_write = [this, slot_index](OdEntry&) { reload(slots_[slot_index]); };
  for (std::uint8_t i = 1; i <= slot.capacity; ++i) {
    OdEntry* me = od_.find(mi, i);
    if (me == nullptr) break;
    me->on_write = [this, slot_index, mi](const OdEntry&, std::uint64_t, std::span<const std::uint8_t>) {
      Slot& s = slots_[slot_index];
      const OdEntry* cnt = od_.find(mi, 0);
      if (s.enabled || (cnt != nullptr && cnt->raw != 0)) return SdoAbort::data_transfer_state;
      return SdoAbort::none;
    };
  }
}

bool DevicePdos::is_rpdo(const can::CanFrame& f) const {
  if (f.extended || f.rtr || f.error) return false;
  for (const auto& s : slots_) {
    if (s.cfg.direction == PdoDirection::rpdo && s.enabled && s.cfg.cob_id == f.id) return true;
  }
  return false;
}

PdoRxResult DevicePdos::apply_rpdo_from_rt(const can::CanFrame& f) {
  if (f.extended || f.rtr || f.error) return PdoRxResult::not_mine;
  for (auto& s : slots_) {
    if (s.cfg.direction != PdoDirection::rpdo || s.cfg.cob_id != f.id) continue;
    if (!s.enabled || !s.mapping_ok) return PdoRxResult::disabled;
    std::array<std::uint64_t, kPdoMaxEntries> v{};
    if (!pdo_unpack(s.cfg.mapping, f, v)) return PdoRxResult::length_error;
    for (std::size_t i = 0; i < s.cfg.mapping.count; ++i) {
      if (s.targets[i] != nullptr) s.targets[i]->set_raw(v[i]);
    }
    return PdoRxResult::applied;
  }
  return PdoRxResult::not_mine;
}

bool DevicePdos::build_tpdo_from_rt(std::uint16_t number, can::CanFrame& out) {
  for (auto& s : slots_) {
    if (s.cfg.direction != PdoDirection::tpdo || s.cfg.number != number) continue;
    if (!s.enabled || !s.mapping_ok) return false;
    std::array<std::uint64_t, kPdoMaxEntries> v{};
    for (std::size_t i = 0; i < s.cfg.mapping.count; ++i) {
      v[i] = s.targets[i] != nullptr ? s.targets[i]->raw : 0;
    }
    out = can::CanFrame{};
    out.id = s.cfg.cob_id;
    return pdo_pack(s.cfg.mapping, v, out);
  }
  return false;
}

std::size_t DevicePdos::on_sync_from_rt(std::span<can::CanFrame> out, std::int64_t now_ns) {
  std::size_t n = 0;
  for (auto& s : slots_) {
    if (n >= out.size()) break;
    if (s.cfg.direction != PdoDirection::tpdo || !s.enabled || !s.mapping_ok) continue;
    const std::uint8_t t = s.cfg.transmission_type;
    if (t > 240) continue;
    const std::uint32_t every = t == 0 ? 1u : t;
    if (++s.sync_count < every) continue;
    s.sync_count = 0;
    if (sync_inhibit_ && s.inhibit != nullptr && s.inhibit->raw != 0 && s.sent &&
        now_ns - s.last_sent_ns < static_cast<std::int64_t>(s.inhibit->raw) * 100'000) {
      continue;  // within the inhibit time of the last transmission
    }
    if (build_tpdo_from_rt(s.cfg.number, out[n])) {
      ++n;
      s.sent = true;
      s.last_sent_ns = now_ns;
    }
  }
  return n;
}

}  // namespace hdtorque::canopen
