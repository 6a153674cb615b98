#include "drivers/canopen/frame_log.h"

#include <cstdarg>
#include <cstdio>

#include "drivers/canopen/cob_id.h"
#include "drivers/canopen/emcy.h"
#include "drivers/canopen/nmt.h"
#include "drivers/canopen/sdo.h"
#include "drivers/canopen/sync.h"

namespace hdtorque::canopen {

namespace {

__attribute__((format(printf, 1, 2))) std::string fmt(const char* f, ...) {
  char buf[64];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(buf, sizeof buf, f, ap);
  va_end(ap);
  return buf;
}

std::string obj(std::uint16_t index, std::uint8_t sub) { return fmt("0x%04X:%02X", index, sub); }

std::string bytes_hex(const std::uint8_t* d, std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    if (i) s += ' ';
    s += fmt("%02X", d[i]);
  }
  return s;
}

// Value text: small LE numbers as decimal (and hex when > 9), else bytes / printable string.
std::string value_text(std::span<const std::uint8_t> d) {
  if (d.empty()) return "(empty)";
  if (d.size() <= 4) {
    const auto v = static_cast<std::uint32_t>(from_le(d));
    if (v < 0x10000u) return std::to_string(v);
    return fmt("0x%08X", v);
  }
  bool printable = true;
  for (auto c : d) printable = printable && c >= 0x20 && c < 0x7F;
  if (printable) return "\"" + std::string(d.begin(), d.end()) + "\"";
  return "[" + bytes_hex(d.data(), d.size()) + "]";
}

std::string describe_sdo(const can::CanFrame& f, bool request) {
  const auto s = request ? decode_sdo_request(f) : decode_sdo_response(f);
  const auto node = static_cast<unsigned>(f.id & 0x7Fu);
  const std::string head = fmt("SDO node %u ", node) + (request ? "request: " : "answer: ");
  if (!s) return head + "malformed (" + std::to_string(f.len) + " bytes: " + bytes_hex(f.data.data(), f.len) + ")";
  switch (s->type) {
    case SdoFrameType::initiate_download_request:
      if (s->expedited) {
        return head + "download " + obj(s->index, s->subindex) + " = " + value_text({s->data.data(), s->data_len}) +
               " (expedited " + std::to_string(s->data_len) + " byte" + (s->data_len == 1 ? ")" : "s)");
      }
      return head + "download " + obj(s->index, s->subindex) + " segmented" +
             (s->size_indicated ? ", " + std::to_string(s->size) + " bytes" : ", size not indicated");
    case SdoFrameType::download_segment_request:
      return head + "download segment toggle " + std::to_string(s->toggle ? 1 : 0) + (s->last ? " last" : "") +
             " [" + bytes_hex(s->data.data(), s->data_len) + "]";
    case SdoFrameType::initiate_upload_request:
      return head + "upload " + obj(s->index, s->subindex);
    case SdoFrameType::upload_segment_request:
      return head + "upload segment toggle " + std::to_string(s->toggle ? 1 : 0);
    case SdoFrameType::initiate_download_response:
      return head + "download " + obj(s->index, s->subindex) + " ok";
    case SdoFrameType::download_segment_response:
      return head + "download segment toggle " + std::to_string(s->toggle ? 1 : 0) + " ok";
    case SdoFrameType::initiate_upload_response:
      if (s->expedited) {
        return head + "upload " + obj(s->index, s->subindex) + " = " + value_text({s->data.data(), s->data_len});
      }
      return head + "upload " + obj(s->index, s->subindex) + " segmented" +
             (s->size_indicated ? ", " + std::to_string(s->size) + " bytes" : ", size not indicated");
    case SdoFrameType::upload_segment_response:
      return head + "upload segment toggle " + std::to_string(s->toggle ? 1 : 0) + (s->last ? " last" : "") +
             " [" + bytes_hex(s->data.data(), s->data_len) + "]";
    case SdoFrameType::abort:
      return head + "abort " + obj(s->index, s->subindex) + fmt(" 0x%08X (", s->abort_code) +
             sdo_abort_text(s->abort_code) + ")";
    case SdoFrameType::unsupported:
      return head + fmt("unsupported command specifier 0x%02X", f.data[0]);
  }
  return head;
}

}  // namespace

std::string describe_frame(const can::CanFrame& f) { return describe_frame(f, {}); }

std::string describe_frame(const can::CanFrame& f, std::span<const PdoLogLayout> pdos) {
  if (f.error) return fmt("error frame class 0x%08X", f.id);
  const std::string id = f.extended ? fmt("0x%08X ", f.id) : fmt("0x%03X ", f.id);
  if (f.extended) return id + "extended frame (not CANopen) [" + bytes_hex(f.data.data(), f.len) + "]";
  if (f.len > 8) return id + "invalid length " + std::to_string(f.len);
  if (f.rtr) return id + "remote request";
  for (const auto& l : pdos) {
    if (l.cob_id != f.id) continue;
    std::array<std::uint64_t, kPdoMaxEntries> v{};
    if (!pdo_unpack(l.mapping, f, v)) {
      return id + l.name + ": length " + std::to_string(f.len) + ", expected " +
             std::to_string(l.mapping.frame_length()) + " [" + bytes_hex(f.data.data(), f.len) + "]";
    }
    std::string s = id + l.name + ":";
    for (std::size_t i = 0; i < l.mapping.count; ++i) {
      const std::string name = i < l.fields.size() ? l.fields[i] : obj(l.mapping.entries[i].index, l.mapping.entries[i].subindex);
      const bool sg = i < l.is_signed.size() && l.is_signed[i];
      s += " " + name + "=" +
           (sg ? std::to_string(sign_extend(v[i], l.mapping.entries[i].bits)) : std::to_string(v[i]));
      if (!sg && name.find("word") != std::string::npos) s += fmt(" (0x%04X)", static_cast<unsigned>(v[i]));
    }
    return s;
  }
  const FrameClass c = classify(f);
  switch (c.kind) {
    case FrameKind::nmt: {
      const auto m = decode_nmt(f);
      if (!m) return id + "NMT malformed [" + bytes_hex(f.data.data(), f.len) + "]";
      return id + "NMT " + nmt_command_name(m->command) + " -> " +
             (m->node == 0 ? std::string("all nodes") : "node " + std::to_string(m->node));
    }
    case FrameKind::sync: {
      const auto m = decode_sync(f);
      if (!m) return id + "SYNC malformed (" + std::to_string(f.len) + " bytes)";
      return id + "SYNC" + (m->counter ? " counter " + std::to_string(*m->counter) : std::string{});
    }
    case FrameKind::emcy: {
      const auto m = decode_emcy(f);
      if (!m) return id + "EMCY node " + std::to_string(c.node) + " malformed (" + std::to_string(f.len) + " bytes)";
      return id + "EMCY node " + std::to_string(m->node) + ": " + fmt("0x%04X ", m->code) + emcy_code_text(m->code) +
             fmt(", register 0x%02X, mfr ", m->error_register) + bytes_hex(m->manufacturer.data(), 5);
    }
    case FrameKind::time:
      return id + "TIME [" + bytes_hex(f.data.data(), f.len) + "]";
    case FrameKind::tpdo:
    case FrameKind::rpdo:
      return id + (c.kind == FrameKind::tpdo ? "TPDO" : "RPDO") + std::to_string(c.pdo_number) + " node " +
             std::to_string(c.node) + " [" + bytes_hex(f.data.data(), f.len) + "]";
    case FrameKind::sdo_rx:
      return id + describe_sdo(f, true);
    case FrameKind::sdo_tx:
      return id + describe_sdo(f, false);
    case FrameKind::nmt_error_control: {
      const auto hb = decode_heartbeat(f);
      if (!hb) return id + "heartbeat node " + std::to_string(c.node) + " malformed [" + bytes_hex(f.data.data(), f.len) + "]";
      if (hb->state == NmtState::boot_up) return id + "boot-up node " + std::to_string(hb->node);
      return id + "heartbeat node " + std::to_string(hb->node) + ": " + nmt_state_name(hb->state);
    }
    case FrameKind::unknown:
      break;
  }
  return id + "unknown COB-ID [" + bytes_hex(f.data.data(), f.len) + "]";
}

std::string describe_sdo_result(bool upload, std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                                const SdoError& err) {
  std::string s = std::string("SDO ") + (upload ? "upload " : "download ") + obj(index, sub);
  if (!upload) s += " = " + value_text(data);
  if (err) return s + " -> " + (err.local ? "local abort " : "abort ") + fmt("0x%08X (", static_cast<unsigned>(err.code)) +
                  sdo_abort_text(err.code) + ")";
  if (upload) return s + " -> " + value_text(data);
  return s + " -> ok";
}

std::string to_candump(const can::CanFrame& f) {
  std::string s = f.extended ? fmt("%08X#", f.id) : fmt("%03X#", f.id);
  if (f.rtr) return s + "R";
  for (std::size_t i = 0; i < f.len && i < 8; ++i) s += fmt("%02X", f.data[i]);
  return s;
}

bool from_candump(const std::string& text, can::CanFrame& out) {
  const auto hash = text.find('#');
  if (hash == std::string::npos || hash == 0 || hash > 8) return false;
  can::CanFrame f;
  std::uint32_t id = 0;
  for (std::size_t i = 0; i < hash; ++i) {
    const char c = text[i];
    int v = -1;
    if (c >= '0' && c <= '9') v = c - '0';
    if (c >= 'a' && c <= 'f') v = c - 'a' + 10;
    if (c >= 'A' && c <= 'F') v = c - 'A' + 10;
    if (v < 0) return false;
    id = id * 16 + static_cast<std::uint32_t>(v);
  }
  f.id = id;
  f.extended = hash == 8;
  if (!f.extended && id > 0x7FF) return false;
  std::string rest = text.substr(hash + 1);
  if (rest == "R") {
    f.rtr = true;
    out = f;
    return true;
  }
  std::string hexd;
  for (char c : rest) {
    if (c != '.') hexd += c;
  }
  if (hexd.size() % 2 != 0 || hexd.size() > 16) return false;
  for (std::size_t i = 0; i < hexd.size(); i += 2) {
    unsigned v = 0;
    if (std::sscanf(hexd.c_str() + i, "%2x", &v) != 1) return false;
    f.data[i / 2] = static_cast<std::uint8_t>(v);
  }
  f.len = static_cast<std::uint8_t>(hexd.size() / 2);
  out = f;
  return true;
}

}  // namespace hdtorque::canopen
