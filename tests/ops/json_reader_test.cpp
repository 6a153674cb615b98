// The small JSON reader (daemon/ctl/json_reader.h) and read_status_json, the client's reading of
// what render_status_json writes (control_render.h).
#include "daemon/ctl/json_reader.h"

#include <gtest/gtest.h>

#include <string>

#include "daemon/ctl/control_render.h"
#include "ops_test_util.h"

using namespace hdtorque::ctl;

TEST(JsonReader, reads_objects_arrays_strings_numbers_and_literals) {
  const auto v = parse_json(R"( {"a": [1, -2.5e1, true, false, null], "s": "x\"\\\n\u00e9", "o": {}} )");
  ASSERT_TRUE(v) << v.message();
  ASSERT_EQ(v->get("a").items().size(), 5u);
  EXPECT_EQ(v->get("a").items()[1].as_number(), -25.0);
  EXPECT_TRUE(v->get("a").items()[2].as_bool());
  EXPECT_TRUE(v->get("a").items()[4].is_null());
  EXPECT_EQ(v->get("s").as_string(), "x\"\\\n\xc3\xa9");
  EXPECT_EQ(v->get("o").type(), JsonValue::Type::object);
  EXPECT_TRUE(v->get("missing").is_null());
  EXPECT_EQ(v->get("s").as_number(7.0), 7.0);  // another type: the fallback
}

TEST(JsonReader, refuses_broken_text_with_the_place) {
  for (const char* text : {"", "{", "{\"a\" 1}", "[1,]", "\"abc", "{\"a\":1} x", "tru", "[1 2]", "\"\\q\""}) {
    const auto parsed = parse_json(text);
    EXPECT_FALSE(parsed) << text;
    EXPECT_NE(parsed.message().find("byte"), std::string::npos) << text << ": " << parsed.message();
  }
}

TEST(JsonReader, status_json_reads_back_names_and_the_identification_run) {
  StatusReport r = test::FakeHandler::sample_status();
  r.axes[1].name = "joint2";
  r.axes[1].identification.state = "running";
  r.axes[1].identification.mode = "free";
  r.axes[1].identification.period = 3;
  r.axes[1].identification.periods = 4;
  r.axes[1].identification.samples = 7000;
  r.axes[1].identification.total_samples = 10000;
  r.axes[1].identification.record_path = "/tmp/a.record.csv";
  r.axes[1].identification.stop_reason = "x, record y";
  r.axes[1].identification.hold = true;
  const auto back = read_status_json(render_status_json(r));
  ASSERT_TRUE(back) << back.message();
  ASSERT_EQ(back->axes.size(), 2u);
  EXPECT_EQ(back->axes[0].name, "joint \"1\"");
  EXPECT_EQ(back->axes[1].index, 1);
  EXPECT_EQ(back->axes[1].node_id, 6);
  EXPECT_EQ(render_ident_text(back->axes[1].identification), render_ident_text(r.axes[1].identification));
  EXPECT_FALSE(read_status_json("{\"daemon_state\": \"running\"}"));
  EXPECT_FALSE(read_status_json(render_status_text(r)));
}
