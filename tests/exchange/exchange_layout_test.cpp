// Layout of the torque-exchange segment (include/hdtorque/exchange.h): sizes, offsets and
// cache-line separation that other-language clients rely on, and the Python client's table
// (clients/python/hdtorque_client.py) checked field by field against offsetof()/sizeof().
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "hdtorque/exchange.h"

namespace ex = hdtorque::exchange;

namespace {

#define HDT_FIELD(block, type, field) \
  out << (first ? "" : ",\n") << " \"" #block "." #field "\": [" << (base + offsetof(type, field)) << ", " \
      << sizeof(static_cast<type*>(nullptr)->field) << "]";                                              \
  first = false

// Every field of the three blocks as {"block.field": [absolute offset, size]}.
std::string layout_json() {
  std::ostringstream out;
  bool first = true;
  out << "{\n";
  std::size_t base = offsetof(ex::Segment, header);
  HDT_FIELD(header, ex::Header, magic);
  HDT_FIELD(header, ex::Header, version);
  HDT_FIELD(header, ex::Header, size);
  HDT_FIELD(header, ex::Header, period_ns);
  HDT_FIELD(header, ex::Header, creator_pid);
  HDT_FIELD(header, ex::Header, reserved0);
  HDT_FIELD(header, ex::Header, axis_name);
  base = offsetof(ex::Segment, command);
  HDT_FIELD(command, ex::CommandBlock, seq);
  HDT_FIELD(command, ex::CommandBlock, reserved1);
  HDT_FIELD(command, ex::CommandBlock, layout_version);
  HDT_FIELD(command, ex::CommandBlock, reference_nm);
  HDT_FIELD(command, ex::CommandBlock, feedforward_nm);
  HDT_FIELD(command, ex::CommandBlock, flags);
  HDT_FIELD(command, ex::CommandBlock, client_pid);
  HDT_FIELD(command, ex::CommandBlock, client_seq);
  HDT_FIELD(command, ex::CommandBlock, client_time_ns);
  HDT_FIELD(command, ex::CommandBlock, token);
  base = offsetof(ex::Segment, state);
  HDT_FIELD(state, ex::StateBlock, seq);
  HDT_FIELD(state, ex::StateBlock, cycle);
  HDT_FIELD(state, ex::StateBlock, sync_time_ns);
  HDT_FIELD(state, ex::StateBlock, sensor_torque_nm);
  HDT_FIELD(state, ex::StateBlock, motor_position_rad);
  HDT_FIELD(state, ex::StateBlock, motor_speed_rad_s);
  HDT_FIELD(state, ex::StateBlock, applied_torque_nm);
  HDT_FIELD(state, ex::StateBlock, u_ff_nm);
  HDT_FIELD(state, ex::StateBlock, reference_nm);
  HDT_FIELD(state, ex::StateBlock, afc_amplitude_nm);
  HDT_FIELD(state, ex::StateBlock, afc_harmonic);
  HDT_FIELD(state, ex::StateBlock, afc_count);
  HDT_FIELD(state, ex::StateBlock, statusword);
  HDT_FIELD(state, ex::StateBlock, fault_flags);
  HDT_FIELD(state, ex::StateBlock, source);
  HDT_FIELD(state, ex::StateBlock, writer_pid);
  HDT_FIELD(state, ex::StateBlock, afc_on);
  HDT_FIELD(state, ex::StateBlock, rejected);
  HDT_FIELD(state, ex::StateBlock, stale_switches);
  HDT_FIELD(state, ex::StateBlock, resume_switches);
  HDT_FIELD(state, ex::StateBlock, client_seq_seen);
  HDT_FIELD(state, ex::StateBlock, torque_limit_nm);
  base = offsetof(ex::CommandFileV4, preview);
  HDT_FIELD(preview, ex::PreviewBlock, seq);
  HDT_FIELD(preview, ex::PreviewBlock, client_seq);
  HDT_FIELD(preview, ex::PreviewBlock, reference_rate_nm_s);
  out << ",\n \"_segment_size\": [0, " << sizeof(ex::Segment) << "]";
  out << ",\n \"_command_file_size\": [0, " << sizeof(ex::CommandFileV4) << "]\n}\n";
  return out.str();
}
#undef HDT_FIELD

int run(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

}  // namespace

TEST(ExchangeLayout, blocks_start_on_separate_cache_lines_in_header_command_state_order) {
  EXPECT_EQ(offsetof(ex::Segment, header), 0u);
  EXPECT_EQ(offsetof(ex::Segment, command) % ex::kCacheLine, 0u);
  EXPECT_EQ(offsetof(ex::Segment, state) % ex::kCacheLine, 0u);
  EXPECT_GE(offsetof(ex::Segment, command), sizeof(ex::Header));
  EXPECT_GE(offsetof(ex::Segment, state), offsetof(ex::Segment, command) + sizeof(ex::CommandBlock));
  EXPECT_EQ(alignof(ex::Segment), ex::kCacheLine);
}

TEST(ExchangeLayout, shared_fields_have_fixed_offsets_and_widths) {
  EXPECT_EQ(offsetof(ex::CommandBlock, seq), 0u);
  EXPECT_EQ(offsetof(ex::CommandBlock, reserved1), 8u);
  EXPECT_EQ(offsetof(ex::CommandBlock, token), 56u);
  EXPECT_EQ(offsetof(ex::CommandBlock, client_seq), 40u);
  EXPECT_EQ(offsetof(ex::StateBlock, cycle), 8u);
  EXPECT_EQ(offsetof(ex::StateBlock, source), 180u);
  EXPECT_EQ(offsetof(ex::StateBlock, writer_pid), 184u);
  EXPECT_EQ(sizeof(ex::StateBlock::rejected), 8u * ex::kRejectCount);
  EXPECT_EQ(sizeof(ex::Segment), 448u);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(&ex::kMagic), 8), "HDTQXCH1");
}

TEST(ExchangeLayout, segment_names_accept_only_safe_characters) {
  EXPECT_EQ(ex::segment_name("default", "axis0"), "/hdtorque.default.axis0");
  EXPECT_EQ(ex::segment_name("lab-2", "wrist_1"), "/hdtorque.lab-2.wrist_1");
  EXPECT_EQ(ex::segment_name("", "axis0"), "");
  EXPECT_EQ(ex::segment_name("a/b", "axis0"), "");
  EXPECT_EQ(ex::segment_name("default", "axis.0"), "");
  EXPECT_EQ(ex::segment_name("default", std::string(32, 'a')), "");
  EXPECT_EQ(ex::segment_name("default", std::string(31, 'a')), "/hdtorque.default." + std::string(31, 'a'));
}

TEST(ExchangeLayout, python_client_table_matches_every_cpp_offset_and_size) {
  char path[] = "/tmp/hdt-layout-XXXXXX";
  const int fd = ::mkstemp(path);
  ASSERT_GE(fd, 0);
  ::close(fd);
  {
    std::ofstream f(path);
    f << layout_json();
  }
  const std::string cmd = std::string("/usr/bin/python3 ") + HDT_SOURCE_DIR + "/tests/exchange/check_python_layout.py " +
                          path + " " + HDT_SOURCE_DIR + "/clients/python";
  EXPECT_EQ(run(cmd), 0) << "layout JSON kept at " << path;
  if (!HasFailure()) ::unlink(path);
}
