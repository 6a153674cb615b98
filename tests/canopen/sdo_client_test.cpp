// SDO client against a scripted server, frame by frame (byte-exact CiA 301 frames).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "drivers/canopen/sdo.h"
#include "test_util.h"

namespace hdtorque::canopen {
using test::C;
using test::F;

namespace {
constexpr std::int64_t kMs = 1'000'000;

std::string next_tx(SdoClient& c) {
  can::CanFrame f;
  if (!c.pop_tx(f)) return "(none)";
  return C(f);
}
std::string str(std::span<const std::uint8_t> d) { return std::string(d.begin(), d.end()); }
}  // namespace

TEST(SdoCodec, request_and_response_command_specifiers_decode_by_direction) {
  // 0x60 is "upload segment, toggle 0" from a client, "initiate download response" from a server.
  const auto rq = decode_sdo_request(F("605#6000000000000000"));
  ASSERT_TRUE(rq);
  EXPECT_EQ(rq->type, SdoFrameType::upload_segment_request);
  const auto rs = decode_sdo_response(F("585#6060600000000000"));
  ASSERT_TRUE(rs);
  EXPECT_EQ(rs->type, SdoFrameType::initiate_download_response);
  EXPECT_EQ(rs->index, 0x6060);
  const auto exp = decode_sdo_request(F("605#2F6060000A000000"));
  ASSERT_TRUE(exp);
  EXPECT_EQ(exp->type, SdoFrameType::initiate_download_request);
  EXPECT_TRUE(exp->expedited);
  EXPECT_TRUE(exp->size_indicated);
  EXPECT_EQ(exp->data_len, 1);
  EXPECT_EQ(exp->data[0], 10);
  const auto ab = decode_sdo_response(F("585#8060600030000906"));
  ASSERT_TRUE(ab);
  EXPECT_EQ(ab->type, SdoFrameType::abort);
  EXPECT_EQ(ab->abort_code, 0x06090030u);
  EXPECT_FALSE(decode_sdo_response(F("585#43001000")));             // short
  EXPECT_FALSE(decode_sdo_response(F("605#4300100092010200")));     // a request id
  EXPECT_FALSE(decode_sdo_request(F("605#2400100000000000")));      // segmented with n != 0
  EXPECT_EQ(decode_sdo_request(F("605#C000100000000000"))->type, SdoFrameType::unsupported);  // block
}

TEST(SdoCodec, encoders_are_byte_exact) {
  const std::uint8_t one[] = {10};
  const std::uint8_t two[] = {0x34, 0x12};
  const std::uint8_t four[] = {0x92, 0x01, 0x02, 0x00};
  EXPECT_EQ(C(encode_sdo_download_expedited(5, 0x6060, 0, one)), "605#2F6060000A000000");
  EXPECT_EQ(C(encode_sdo_download_expedited(5, 0x1017, 0, two)), "605#2B17100034120000");
  EXPECT_EQ(C(encode_sdo_download_expedited(5, 0x1006, 0, four)), "605#2306100092010200");
  EXPECT_EQ(C(encode_sdo_download_initiate(5, 0x1008, 0, 10u)), "605#210810000A000000");
  EXPECT_EQ(C(encode_sdo_download_initiate(5, 0x1008, 0, std::nullopt)), "605#2008100000000000");
  const std::uint8_t seg[] = {'a', 'b', 'c'};
  EXPECT_EQ(C(encode_sdo_download_segment(5, true, true, seg)), "605#1961626300000000");
  EXPECT_EQ(C(encode_sdo_upload_initiate(5, 0x1018, 1)), "605#4018100100000000");
  EXPECT_EQ(C(encode_sdo_upload_segment_request(5, false)), "605#6000000000000000");
  EXPECT_EQ(C(encode_sdo_upload_segment_request(5, true)), "605#7000000000000000");
  EXPECT_EQ(C(encode_sdo_download_initiate_response(5, 0x6060, 0)), "585#6060600000000000");
  EXPECT_EQ(C(encode_sdo_download_segment_response(5, true)), "585#3000000000000000");
  EXPECT_EQ(C(encode_sdo_upload_expedited_response(5, 0x1000, 0, four)), "585#4300100092010200");
  EXPECT_EQ(C(encode_sdo_upload_expedited_response(5, 0x6061, 0, one)), "585#4F6160000A000000");
  EXPECT_EQ(C(encode_sdo_upload_expedited_response(5, 0x6061, 0, one, false)), "585#426160000A000000");
  EXPECT_EQ(C(encode_sdo_upload_initiate_response(5, 0x1008, 0, 20u)), "585#4108100014000000");
  EXPECT_EQ(C(encode_sdo_upload_segment_response(5, false, false, std::span<const std::uint8_t>(four, 4))),
            "585#0692010200000000");
  EXPECT_EQ(C(encode_sdo_abort(5, 0x6060, 0, 0x06090030, false)), "585#8060600030000906");
  EXPECT_EQ(C(encode_sdo_abort(5, 0x6060, 0, 0x05040000, true)), "605#8060600000000405");
}

TEST(SdoClient, expedited_upload_with_size) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1000, 0, 0);
  EXPECT_EQ(next_tx(c), "605#4000100000000000");
  EXPECT_TRUE(c.on_frame(F("585#4300100092010200"), 1 * kMs));
  EXPECT_EQ(c.status(), SdoClient::Status::done);
  EXPECT_EQ(from_le(c.data()), 0x00020192u);
  EXPECT_EQ(c.data().size(), 4u);
}

TEST(SdoClient, expedited_upload_without_size_takes_four_bytes) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x6061, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#426160000A000000"), 1);
  ASSERT_EQ(c.status(), SdoClient::Status::done);
  EXPECT_EQ(c.data().size(), 4u);
  EXPECT_EQ(c.data()[0], 10);
}

TEST(SdoClient, segmented_upload_with_size_alternates_toggle) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1008, 0, 0);
  EXPECT_EQ(next_tx(c), "605#4008100000000000");
  c.on_frame(F("585#410810000A000000"), 1);  // 10 bytes follow
  EXPECT_EQ(next_tx(c), "605#6000000000000000");
  c.on_frame(F("585#0068642D76647269"), 2);  // t=0, 7 bytes, not last: "hd-vdri"
  EXPECT_EQ(next_tx(c), "605#7000000000000000");
  c.on_frame(F("585#1B76652000000000"), 3);  // t=1, n=5 -> 2 bytes... 0x1B = t1 n5 c1
  ASSERT_EQ(c.status(), SdoClient::Status::failed);  // 7 + 2 = 9 != 10 indicated
  EXPECT_EQ(c.error().code, SdoAbort::type_length_low);
  EXPECT_EQ(next_tx(c), "605#8008100013000706");
}

TEST(SdoClient, segmented_upload_without_size) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1008, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#4008100000000000"), 1);  // segmented, size not indicated
  EXPECT_EQ(next_tx(c), "605#6000000000000000");
  c.on_frame(F("585#0068642D76647269"), 2);
  EXPECT_EQ(next_tx(c), "605#7000000000000000");
  c.on_frame(F("585#1776650000000000"), 3);  // t=1, n=3 -> 4 bytes "ve\0\0", last
  ASSERT_EQ(c.status(), SdoClient::Status::done);
  EXPECT_EQ(c.data().size(), 11u);
  EXPECT_EQ(str(c.data()).substr(0, 9), "hd-vdrive");
}

TEST(SdoClient, segmented_upload_toggle_error_aborts_with_05030000) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1008, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#4108100014000000"), 1);
  (void)next_tx(c);
  c.on_frame(F("585#1068642D76647269"), 2);  // toggle 1 where 0 is expected
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::toggle_bit);
  EXPECT_TRUE(c.error().local);
  EXPECT_EQ(next_tx(c), "605#8008100000000305");
}

TEST(SdoClient, expedited_download_of_one_two_four_bytes) {
  SdoClient c(5, 100 * kMs);
  const std::uint8_t one[] = {10};
  c.start_download(0x6060, 0, one, 0);
  EXPECT_EQ(next_tx(c), "605#2F6060000A000000");
  c.on_frame(F("585#6060600000000000"), 1);
  EXPECT_EQ(c.status(), SdoClient::Status::done);
  const std::uint8_t four[] = {0xE8, 0x03, 0, 0};
  c.start_download(0x1006, 0, four, 2);
  EXPECT_EQ(next_tx(c), "605#23061000E8030000");
}

TEST(SdoClient, segmented_download_sends_size_and_seven_byte_segments) {
  SdoClient c(5, 100 * kMs);
  const std::string s = "0123456789ABCDE";  // 15 bytes: 7 + 7 + 1
  c.start_download(0x2100, 0, {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}, 0);
  EXPECT_EQ(next_tx(c), "605#210021000F000000");
  c.on_frame(F("585#6000210000000000"), 1);
  EXPECT_EQ(next_tx(c), "605#00" "30313233343536");
  c.on_frame(F("585#2000000000000000"), 2);
  EXPECT_EQ(next_tx(c), "605#10" "37383941424344");
  c.on_frame(F("585#3000000000000000"), 3);
  EXPECT_EQ(next_tx(c), "605#0D45000000000000");  // t=0, n=6, c=1
  EXPECT_TRUE(c.busy());
  c.on_frame(F("585#2000000000000000"), 4);
  EXPECT_EQ(c.status(), SdoClient::Status::done);
}

TEST(SdoClient, segmented_download_toggle_error_in_response) {
  SdoClient c(5, 100 * kMs);
  const std::string s = "0123456789";
  c.start_download(0x2100, 0, {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}, 0);
  (void)next_tx(c);
  c.on_frame(F("585#6000210000000000"), 1);
  (void)next_tx(c);
  c.on_frame(F("585#3000000000000000"), 2);  // toggle 1 for the first segment
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::toggle_bit);
  EXPECT_EQ(next_tx(c), "605#8000210000000305");
}

TEST(SdoClient, server_abort_is_reported_with_node_index_subindex_and_code) {
  SdoClient c(5, 100 * kMs);
  const std::uint8_t v[] = {11};
  c.start_download(0x6060, 0, v, 0);
  (void)next_tx(c);
  c.on_frame(F("585#8060600030000906"), 1);
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::value_range);
  EXPECT_FALSE(c.error().local);
  EXPECT_EQ(c.error().node, 5);
  EXPECT_EQ(c.error().index, 0x6060);
  EXPECT_EQ(c.error().subindex, 0);
  EXPECT_EQ(c.error().message(),
            "SDO node 5 0x6060:00: abort 0x06090030 (invalid value for parameter (download only))");
  EXPECT_EQ(next_tx(c), "(none)");  // no abort is answered with an abort
}

TEST(SdoClient, abort_frame_with_code_zero_still_fails_the_transfer_as_general_error) {
  // A drive that answers 0x80 with code 0x00000000 refused the write all the same: it must not
  // be reported as success (the error's bool would be false for code 0).
  SdoClient c(5, 100 * kMs);
  const std::uint8_t v[] = {10};
  c.start_download(0x6060, 0, v, 0);
  (void)next_tx(c);
  c.on_frame(F("585#8060600000000000"), 1);
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::general);
  EXPECT_TRUE(static_cast<bool>(c.error()));
}

TEST(SdoClient, silent_server_times_out_with_local_abort_05040000) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1018, 1, 0);
  (void)next_tx(c);
  EXPECT_EQ(c.deadline_ns(), 100 * kMs);
  c.poll(99 * kMs);
  EXPECT_TRUE(c.busy());
  c.poll(100 * kMs);
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::timeout);
  EXPECT_TRUE(c.error().local);
  EXPECT_EQ(next_tx(c), "605#8018100100000405");
}

TEST(SdoClient, answer_for_another_index_fails_with_general_error_not_taken_as_ours) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1000, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#4F6160000A000000"), 1);  // 0x6061 answer
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::general);
  EXPECT_EQ(next_tx(c), "605#8000100000000008");
}

TEST(SdoClient, unexpected_command_specifier_aborts_with_05040001) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1000, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#6000100000000000"), 1);  // a download response to an upload
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::bad_command);
  EXPECT_EQ(next_tx(c), "605#8000100001000405");
}

TEST(SdoClient, wrong_length_answer_is_a_protocol_error_other_nodes_are_ignored) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1000, 0, 0);
  (void)next_tx(c);
  EXPECT_FALSE(c.on_frame(F("586#4300100092010200"), 1));  // node 6
  EXPECT_FALSE(c.on_frame(F("705#05"), 1));
  EXPECT_TRUE(c.busy());
  EXPECT_TRUE(c.on_frame(F("585#43001000"), 1));
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::bad_command);
}

TEST(SdoClient, segmented_upload_bigger_than_buffer_is_refused) {
  SdoClient c(5, 100 * kMs);
  c.start_upload(0x1008, 0, 0);
  (void)next_tx(c);
  c.on_frame(F("585#4108100000100000"), 1);  // 4096 bytes indicated
  ASSERT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::out_of_memory);
}

TEST(SdoClient, empty_download_fails_at_once_and_stale_answers_are_ignored) {
  SdoClient c(5, 100 * kMs);
  c.start_download(0x6060, 0, {}, 0);
  EXPECT_EQ(c.status(), SdoClient::Status::failed);
  EXPECT_EQ(c.error().code, SdoAbort::type_length);
  EXPECT_EQ(next_tx(c), "(none)");
  EXPECT_TRUE(c.on_frame(F("585#6060600000000000"), 1));
  EXPECT_EQ(c.status(), SdoClient::Status::failed);
}

TEST(SdoAbortCodes, enum_values_are_the_cia_codes_and_every_one_has_a_text) {
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::toggle_bit), 0x05030000u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::timeout), 0x05040000u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::bad_command), 0x05040001u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::read_only), 0x06010002u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::no_object), 0x06020000u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::type_length), 0x06070010u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::no_subindex), 0x06090011u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::value_range), 0x06090030u);
  EXPECT_EQ(static_cast<std::uint32_t>(SdoAbort::data_transfer_state), 0x08000022u);
  const std::uint32_t codes[] = {0x05030000, 0x05040000, 0x05040001, 0x05040002, 0x05040003, 0x05040004,
                                 0x05040005, 0x06010000, 0x06010001, 0x06010002, 0x06020000, 0x06040041,
                                 0x06040042, 0x06040043, 0x06040047, 0x06060000, 0x06070010, 0x06070012,
                                 0x06070013, 0x06090011, 0x06090030, 0x06090031, 0x06090032, 0x06090036,
                                 0x060A0023, 0x08000000, 0x08000020, 0x08000021, 0x08000022, 0x08000023,
                                 0x08000024};
  for (auto c : codes) {
    EXPECT_TRUE(is_known_sdo_abort(c)) << std::hex << c;
    EXPECT_STRNE(sdo_abort_text(c), "unknown abort code") << std::hex << c;
  }
  EXPECT_FALSE(is_known_sdo_abort(0x12345678));
  EXPECT_STREQ(sdo_abort_text(0x12345678u), "unknown abort code");
}

}  // namespace hdtorque::canopen
