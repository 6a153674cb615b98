// The control protocol without sockets: parsing, validation, serving, rendering.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "daemon/ctl/control_render.h"
#include "daemon/ctl/control_server.h"
#include "ops_test_util.h"

using namespace hdtorque::ctl;
using hdtorque::ctl::test::FakeHandler;
using hdtorque::ctl::test::run_program;

namespace {

template <typename T>
T parse_as(const std::string& line) {
  auto r = parse_request(line);
  if (auto* e = std::get_if<ParseError>(&r)) {
    ADD_FAILURE() << "'" << line << "' rejected: " << e->message;
    return T{};
  }
  const auto* t = std::get_if<T>(&std::get<Request>(r));
  if (t == nullptr) {
    ADD_FAILURE() << "'" << line << "' parsed to another request type";
    return T{};
  }
  return *t;
}

ParseError parse_error(const std::string& line) {
  auto r = parse_request(line);
  if (auto* e = std::get_if<ParseError>(&r)) return *e;
  ADD_FAILURE() << "'" << line << "' was accepted";
  return {};
}

}  // namespace

TEST(ControlProtocol, parses_every_command_into_its_fields) {
  auto afc = parse_as<AfcCommand>("afc on kind=conventional axis=1");
  EXPECT_EQ(afc.action, AfcAction::on);
  EXPECT_EQ(afc.kind, AfcKindRequest::conventional);
  ASSERT_TRUE(afc.axis.has_value());
  EXPECT_EQ(*afc.axis, 1);
  EXPECT_EQ(parse_as<AfcCommand>("afc off").action, AfcAction::off);
  EXPECT_FALSE(parse_as<AfcCommand>("afc off").axis.has_value());
  EXPECT_EQ(parse_as<AfcCommand>("afc reset axis=0").action, AfcAction::reset);
  EXPECT_EQ(parse_as<AfcCommand>("afc on kind=dob").kind, AfcKindRequest::dob);
  EXPECT_EQ(parse_as<AfcCommand>("afc on").kind, AfcKindRequest::configured);

  auto set = parse_as<ReferenceCommand>("reference set -12.5 axis=2");
  EXPECT_EQ(set.kind, ReferenceKind::constant);
  EXPECT_DOUBLE_EQ(set.value_nm, -12.5);
  EXPECT_EQ(set.axis.value_or(-1), 2);
  auto step = parse_as<ReferenceCommand>("reference step to=1.2 from=-1.2 at_s=0.5");
  EXPECT_EQ(step.kind, ReferenceKind::step);
  EXPECT_DOUBLE_EQ(step.value_nm, 1.2);
  EXPECT_DOUBLE_EQ(step.from_nm.value_or(0), -1.2);
  EXPECT_DOUBLE_EQ(step.at_s, 0.5);
  EXPECT_FALSE(parse_as<ReferenceCommand>("reference step to=3").from_nm.has_value());
  auto sine = parse_as<ReferenceCommand>("reference sine amplitude_nm=2 frequency_hz=0.5 offset_nm=1");
  EXPECT_EQ(sine.kind, ReferenceKind::sine);
  EXPECT_DOUBLE_EQ(sine.amplitude_nm, 2.0);
  EXPECT_DOUBLE_EQ(sine.frequency_hz, 0.5);
  EXPECT_DOUBLE_EQ(sine.offset_nm, 1.0);
  auto grav = parse_as<ReferenceCommand>("reference gravity");
  EXPECT_EQ(grav.kind, ReferenceKind::gravity);
  EXPECT_DOUBLE_EQ(grav.amplitude_nm, 35.4);
  EXPECT_DOUBLE_EQ(grav.ratio, 50.0);
  EXPECT_DOUBLE_EQ(parse_as<ReferenceCommand>("reference gravity amplitude_nm=20 ratio=100").ratio, 100.0);
  EXPECT_EQ(parse_as<ReferenceCommand>("reference eq14").kind, ReferenceKind::eq14);
  EXPECT_EQ(parse_as<ReferenceCommand>("reference config axis=0").kind, ReferenceKind::configured);

  auto gain = parse_as<GainCommand>("gain 4 250.5 axis=3");
  EXPECT_EQ(gain.harmonic, 4);
  EXPECT_DOUBLE_EQ(gain.gain, 250.5);
  EXPECT_EQ(gain.axis.value_or(-1), 3);

  auto rec = parse_as<RecordCommand>("record start /var/lib/hdtorque/run1.csv");
  EXPECT_TRUE(rec.start);
  EXPECT_EQ(rec.path, "/var/lib/hdtorque/run1.csv");
  EXPECT_FALSE(parse_as<RecordCommand>("record stop").start);

  EXPECT_EQ(parse_as<FaultResetCommand>("fault reset axis=1").axis.value_or(-1), 1);
  EXPECT_TRUE(parse_as<StatusRequest>("status json").json);
  EXPECT_FALSE(parse_as<StatusRequest>("status").json);
  EXPECT_TRUE(parse_as<StatsRequest>("stats json").json);
  parse_as<PingRequest>("ping");
  parse_as<PingRequest>("ping\r");  // a CRLF client (socat -t CRLF) is fine
}

TEST(ControlProtocol, malformed_requests_are_refused_and_reach_no_handler) {
  const char* bad[] = {
      "", "   ", "frobnicate", "status yaml", "status json json", "stats extra", "ping pong",
      "afc", "afc maybe", "afc on kind=magic", "afc off kind=dob", "afc on axis", "afc on axis=",
      "afc on axis=x", "afc on axis=1.5", "afc on axis=1 axis=2", "afc on color=red",
      "reference", "reference set", "reference set abc", "reference set 1 2", "reference set 1,5",
      "reference set 0x10", "reference step", "reference step from=1", "reference sine amplitude_nm=1",
      "reference warp", "reference eq14 amplitude_nm=3", "gain", "gain 2", "gain two 100", "gain 2 100 7",
      "record", "record start", "record start relative/path.csv", "record start /tmp/dir/",
      "record pause", "record stop now", "fault", "fault clear", "fault reset 1",
      "axis=1 afc on", "afc axis=1 on", "status\tjson", "ping\x01", "r\303\251ference set 1",
  };
  FakeHandler h;
  for (const char* line : bad) {
    std::string resp = serve_request_line(line, h);
    EXPECT_EQ(resp.rfind("ERR malformed ", 0), 0u) << "'" << line << "' -> " << resp;
    EXPECT_EQ(resp.back(), '\n');
    EXPECT_EQ(std::count(resp.begin(), resp.end(), '\n'), 1) << resp;
  }
  EXPECT_EQ(h.call_count(), 0);
}

TEST(ControlProtocol, out_of_range_values_are_refused_with_range_error) {
  const char* bad[] = {
      "reference set nan", "reference set inf", "reference set -inf", "reference set 1e400",
      "reference set 20000", "reference step to=1 at_s=-1", "reference sine amplitude_nm=-1 frequency_hz=1",
      "reference sine amplitude_nm=9000 frequency_hz=1 offset_nm=2000", "reference gravity ratio=0",
      "gain 0 100", "gain 65 100", "gain 2 -1", "gain 2 1e7", "gain 2 NaN", "afc on axis=128",
      "afc on axis=-1", "fault reset axis=99999999999999999999",
  };
  FakeHandler h;
  for (const char* line : bad) {
    std::string resp = serve_request_line(line, h);
    EXPECT_EQ(resp.rfind("ERR range ", 0), 0u) << "'" << line << "' -> " << resp;
  }
  EXPECT_EQ(parse_error("gain 0 1").kind, ErrorKind::range);
  EXPECT_NE(parse_error("gain 0 1").message.find("gain HARMONIC"), std::string::npos);
  EXPECT_EQ(parse_error("gain x 1").kind, ErrorKind::malformed);
  std::string long_path = "record start /" + std::string(2000, 'a');
  EXPECT_EQ(serve_request_line(long_path, h).rfind("ERR range ", 0), 0u);
  EXPECT_EQ(h.call_count(), 0);
}

TEST(ControlProtocol, the_handler_result_becomes_the_status_line) {
  FakeHandler h;
  EXPECT_EQ(serve_request_line("ping", h), "OK pong\n");
  EXPECT_EQ(serve_request_line("afc on", h), "OK\n");
  h.next_result = CommandResult::success("AFC on for 2 axes");
  EXPECT_EQ(serve_request_line("afc on", h), "OK AFC on for 2 axes\n");
  h.next_result = CommandResult::fail(ErrorKind::state, "axis 1 is faulted\nsecond line");
  EXPECT_EQ(serve_request_line("afc on", h), "ERR state axis 1 is faulted second line\n");
  h.next_result = CommandResult::fail(ErrorKind::range, "harmonic 3 is not configured");
  EXPECT_EQ(serve_request_line("gain 3 10", h), "ERR range harmonic 3 is not configured\n");
  h.throw_on_gain = true;
  EXPECT_EQ(serve_request_line("gain 2 10", h).rfind("ERR internal ", 0), 0u);
  EXPECT_EQ(h.call_count(), 5);
}

TEST(ControlProtocol, status_payload_lines_are_prefixed_so_they_cannot_look_like_a_status_line) {
  FakeHandler h;
  h.status.daemon_state = "OK";  // a hostile value must stay inside a payload line
  std::string resp = serve_request_line("status", h);
  std::size_t pos = 0, lines = 0;
  while (pos < resp.size()) {
    auto nl = resp.find('\n', pos);
    ASSERT_NE(nl, std::string::npos);
    std::string ln = resp.substr(pos, nl - pos);
    ++lines;
    if (nl + 1 < resp.size()) {
      EXPECT_EQ(ln.front(), '|') << ln;
    } else {
      EXPECT_EQ(ln, "OK");
    }
    pos = nl + 1;
  }
  EXPECT_GT(lines, 5u);
}

TEST(ControlRender, status_text_shows_states_faults_afc_and_reference) {
  std::string t = render_status_text(FakeHandler::sample_status());
  EXPECT_NE(t.find("NMT operational"), std::string::npos) << t;
  EXPECT_NE(t.find("CiA 402 operation enabled (statusword 0x0237)"), std::string::npos) << t;
  EXPECT_NE(t.find("FAULT 0x2310 overcurrent"), std::string::npos) << t;
  EXPECT_NE(t.find("harmonic 2: gain 100.000  amplitude 0.7500 Nm"), std::string::npos) << t;
  EXPECT_NE(t.find("harmonic 4"), std::string::npos) << t;
  EXPECT_NE(t.find("FROZEN"), std::string::npos) << t;
  EXPECT_NE(t.find("reference constant 3.250 Nm"), std::string::npos) << t;
  EXPECT_NE(t.find("missed TPDOs 3"), std::string::npos) << t;
  EXPECT_NE(t.find("faults seen: 1"), std::string::npos) << t;
  EXPECT_NE(t.find("axis 1  emcy  0x2310  overcurrent"), std::string::npos) << t;
}

// Per axis: whether it is controlling, what the service waits for, and the last error, in text and
// JSON (a wrong node id must not look like "no fault").
TEST(ControlRender, status_shows_per_axis_controlling_waiting_for_and_last_error_in_text_and_json) {
  auto st = FakeHandler::sample_status();
  st.axes[0].phase = "running";
  st.axes[0].controlling = true;
  st.axes[1].phase = "booting";
  st.axes[1].controlling = false;
  st.axes[1].waiting_for = "boot-up of node 6 (no answer since 12 s)";
  st.axes[1].last_error = "boot: no boot-up (706 00) within 3000 ms (1.0 s ago)";
  const std::string t = render_status_text(st);
  const auto a1 = t.find("axis 1 ");
  ASSERT_NE(a1, std::string::npos) << t;
  EXPECT_NE(t.substr(0, a1).find("  controlling (running)\n"), std::string::npos) << t;
  EXPECT_NE(t.substr(0, a1).find("  last error: none\n"), std::string::npos) << t;
  EXPECT_NE(t.find("  not controlling (booting), waiting for boot-up of node 6 (no answer since 12 s)\n", a1),
            std::string::npos) << t;
  EXPECT_NE(t.find("  last error: boot: no boot-up (706 00) within 3000 ms (1.0 s ago)\n", a1), std::string::npos) << t;
  const std::string j = render_status_json(st);
  auto py = run_program({"/usr/bin/python3", "-c",
                         "import json,sys; d=json.load(sys.stdin); a=d['axes'];"
                         "print(a[0]['controlling'], a[1]['controlling'], a[1]['phase']);"
                         "print(a[1]['waiting_for']); print(a[1]['last_error']); print(repr(a[0]['waiting_for']))"},
                        std::nullopt, std::nullopt, j);
  ASSERT_EQ(py.exit_code, 0) << py.err << j;
  EXPECT_EQ(py.out, "True False booting\nboot-up of node 6 (no answer since 12 s)\n"
                    "boot: no boot-up (706 00) within 3000 ms (1.0 s ago)\n''\n");
}

TEST(ControlRender, json_quote_escapes_quotes_backslashes_and_control_bytes) {
  EXPECT_EQ(json_quote("plain"), "\"plain\"");
  EXPECT_EQ(json_quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(json_quote("x\ny\t\x01"), "\"x\\ny\\t\\u0001\"");
  EXPECT_EQ(json_quote("\xce\xbc" "s"), "\"\xce\xbc" "s\"");
}

// An independent JSON parser (Python's) reads what we wrote by hand and finds the values.
TEST(ControlRender, status_and_stats_json_parse_with_an_independent_parser) {
  auto st = FakeHandler::sample_status();
  st.axes[0].torque_nm = std::nan("");  // non-finite numbers must become null, not "nan"
  std::string json = render_status_json(st);
  const std::string check_status =
      "import json,sys\n"
      "d=json.load(sys.stdin)\n"
      "a=d['axes']\n"
      "assert d['daemon_state']=='running' and d['interface']=='vcan0', d\n"
      "assert a[0]['name']=='joint \"1\"' and a[0]['nmt_state']=='operational'\n"
      "assert a[0]['cia402_state']=='operation enabled' and a[0]['statusword']==0x237\n"
      "assert a[0]['torque_nm'] is None\n"
      "assert a[0]['afc']['kind']=='dob' and a[0]['afc']['harmonics'][0]['harmonic']==2\n"
      "assert abs(a[0]['afc']['harmonics'][0]['amplitude_nm']-0.75)<1e-12\n"
      "assert a[0]['afc']['harmonics'][1]['frozen'] is True\n"
      "assert a[1]['fault']=={'active':True,'code':0x2310,'text':'overcurrent'}\n"
      "assert a[0]['reference']=={'kind':'constant','value_nm':3.25}\n"
      "assert d['cycle']['wakeup_lateness']['max_us']==120 and d['cycle']['missed_tpdos']==3\n"
      "assert d['faults_total']==1 and d['recent_faults'][0]['source']=='emcy'\n"
      "print('ok')\n";
  auto r = run_program({"/usr/bin/python3", "-c", check_status}, std::nullopt, std::nullopt, json);
  EXPECT_EQ(r.exit_code, 0) << r.err << "\n" << json;
  EXPECT_EQ(r.out, "ok\n");

  std::string sj = render_stats_json(FakeHandler::sample_stats());
  const std::string check_stats =
      "import json,sys\n"
      "d=json.load(sys.stdin)\n"
      "h=d['histograms'][0]\n"
      "assert h['name']=='wakeup_lateness' and h['upper_edges']==[10,20,50] and h['counts']==[70,20,8,1]\n"
      "assert d['counters']=={'axis0.emcy':2} and d['cycle']['cycles']==99\n"
      "print('ok')\n";
  r = run_program({"/usr/bin/python3", "-c", check_stats}, std::nullopt, std::nullopt, sj);
  EXPECT_EQ(r.exit_code, 0) << r.err << "\n" << sj;
}

TEST(ControlRender, stats_text_draws_histogram_bars_scaled_to_the_peak) {
  std::string t = render_stats_text(FakeHandler::sample_stats());
  EXPECT_NE(t.find("histogram wakeup_lateness [us], 99 samples"), std::string::npos) << t;
  EXPECT_NE(t.find(std::string(40, '#')), std::string::npos) << t;  // the peak bin is full width
  EXPECT_NE(t.find("> 50.0"), std::string::npos) << t;             // overflow bin
  EXPECT_NE(t.find("axis0.emcy 2"), std::string::npos) << t;
}

TEST(ControlProtocol, identify_start_and_abort_parse_into_their_fields_with_the_documented_defaults) {
  auto d = parse_as<IdentifyCommand>("identify start axis=1 record=/tmp/a.record.csv");
  EXPECT_TRUE(d.start);
  EXPECT_EQ(d.axis.value_or(-1), 1);
  EXPECT_EQ(d.record_path, "/tmp/a.record.csv");
  EXPECT_DOUBLE_EQ(d.amplitude_nm, 5.0);
  EXPECT_DOUBLE_EQ(d.bias_nm, 2.0);
  EXPECT_DOUBLE_EQ(d.f_lo_hz, 2.0);
  EXPECT_DOUBLE_EQ(d.f_hi_hz, 250.0);
  EXPECT_EQ(d.periods, 4);
  EXPECT_EQ(d.samples, 2000);
  EXPECT_TRUE(d.locked);
  auto c = parse_as<IdentifyCommand>(
      "identify start axis=0 record=/var/lib/hdtorque/x.csv amplitude_nm=3.5 bias_nm=-1.5 band=1.5..120 periods=6 "
      "samples=1000 mode=free seed=9");
  EXPECT_DOUBLE_EQ(c.amplitude_nm, 3.5);
  EXPECT_DOUBLE_EQ(c.bias_nm, -1.5);
  EXPECT_DOUBLE_EQ(c.f_lo_hz, 1.5);
  EXPECT_DOUBLE_EQ(c.f_hi_hz, 120.0);
  EXPECT_EQ(c.periods, 6);
  EXPECT_EQ(c.samples, 1000);
  EXPECT_FALSE(c.locked);
  EXPECT_EQ(c.seed, 9);
  EXPECT_TRUE(parse_as<IdentifyCommand>("identify start axis=0 record=/a mode=locked").locked);
  auto a = parse_as<IdentifyCommand>("identify abort");
  EXPECT_FALSE(a.start);
  EXPECT_FALSE(a.axis.has_value());
  EXPECT_EQ(parse_as<IdentifyCommand>("identify abort axis=3").axis.value_or(-1), 3);
  FakeHandler h;
  EXPECT_EQ(serve_request_line("identify start axis=0 record=/tmp/r.csv periods=3", h), "OK\n");
  ASSERT_TRUE(h.identify.has_value());
  EXPECT_EQ(h.identify->periods, 3);
}

TEST(ControlProtocol, identify_start_selects_the_excitation_kind_and_refuses_unknown_ones) {
  EXPECT_EQ(parse_as<IdentifyCommand>("identify start axis=0 record=/a").excitation, "multisine");
  EXPECT_EQ(parse_as<IdentifyCommand>("identify start axis=0 record=/a excitation=odd_multisine").excitation,
            "odd_multisine");
  EXPECT_EQ(parse_as<IdentifyCommand>("identify start axis=0 record=/a excitation=chirp").excitation, "chirp");
  FakeHandler h;
  const std::string r = serve_request_line("identify start axis=0 record=/a excitation=square", h);
  EXPECT_EQ(r.rfind("ERR malformed", 0), 0u) << r;
  EXPECT_NE(r.find("excitation must be multisine, odd_multisine or chirp"), std::string::npos) << r;
  EXPECT_FALSE(h.identify.has_value());
}

TEST(ControlProtocol, identify_requests_with_bad_syntax_or_values_never_reach_the_handler) {
  const char* malformed_lines[] = {
      "identify", "identify go", "identify start", "identify start axis=0", "identify start record=/a.csv",
      "identify start axis=0 record=rel.csv", "identify start axis=0 record=/tmp/", "identify start axis=0 record=/a x",
      "identify start axis=0 record=/a band=2-250", "identify start axis=0 record=/a band=..250",
      "identify start axis=0 record=/a mode=loose", "identify start axis=0 record=/a periods=two",
      "identify start axis=0 record=/a colour=red", "identify abort record=/a", "identify abort now",
      "identify start axis=0 record=/a amplitude_nm=", "identify start axis=0 record=/a seed=1.5",
  };
  const char* range_lines[] = {
      "identify start axis=0 record=/a amplitude_nm=0", "identify start axis=0 record=/a amplitude_nm=-1",
      "identify start axis=0 record=/a amplitude_nm=nan", "identify start axis=0 record=/a bias_nm=inf",
      "identify start axis=0 record=/a band=250..2", "identify start axis=0 record=/a band=0..250",
      "identify start axis=0 record=/a band=2..1e9", "identify start axis=0 record=/a periods=1",
      "identify start axis=0 record=/a periods=1001", "identify start axis=0 record=/a samples=63",
      "identify start axis=0 record=/a samples=2000000", "identify start axis=128 record=/a",
      "identify start axis=0 record=/a amplitude_nm=6000 bias_nm=6000", "identify abort axis=-1",
      "identify start axis=0 record=/a seed=-1",
  };
  FakeHandler h;
  for (const char* line : malformed_lines) {
    const std::string resp = serve_request_line(line, h);
    EXPECT_EQ(resp.rfind("ERR malformed ", 0), 0u) << "'" << line << "' -> " << resp;
  }
  for (const char* line : range_lines) {
    const std::string resp = serve_request_line(line, h);
    EXPECT_EQ(resp.rfind("ERR range ", 0), 0u) << "'" << line << "' -> " << resp;
  }
  const std::string long_path = "identify start axis=0 record=/" + std::string(2000, 'a');
  EXPECT_EQ(serve_request_line(long_path, h).rfind("ERR range ", 0), 0u);
  EXPECT_EQ(h.call_count(), 0);
}

TEST(ControlRender, status_shows_identification_progress_in_text_and_json) {
  auto st = FakeHandler::sample_status();
  auto& id = st.axes[0].identification;
  id.state = "running";
  id.mode = "locked";
  id.period = 2;
  id.periods = 4;
  id.samples = 4100;
  id.total_samples = 10000;
  id.record_path = "/tmp/x.record.csv";
  st.axes[1].identification.state = "aborted";
  st.axes[1].identification.stop_reason = "drive fault";
  st.axes[1].identification.hold = true;
  const std::string text = render_status_text(st);
  EXPECT_NE(text.find("identification: running (locked), period 2 of 4, samples 4100 of 10000, record "
                      "/tmp/x.record.csv"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("stop reason: drive fault"), std::string::npos) << text;
  EXPECT_NE(text.find("holding zero torque"), std::string::npos) << text;
  const std::string json = render_status_json(st);
  const std::string check =
      "import json,sys\n"
      "d=json.load(sys.stdin)\n"
      "i=d['axes'][0]['identification']\n"
      "assert i['state']=='running' and i['period']==2 and i['periods']==4 and i['samples']==4100, i\n"
      "assert i['record_path']=='/tmp/x.record.csv' and i['hold'] is False\n"
      "j=d['axes'][1]['identification']\n"
      "assert j['state']=='aborted' and j['stop_reason']=='drive fault' and j['hold'] is True, j\n"
      "print('ok')\n";
  auto r = run_program({"/usr/bin/python3", "-c", check}, std::nullopt, std::nullopt, json);
  EXPECT_EQ(r.exit_code, 0) << r.err << "\n" << json;
}

TEST(ControlRender, status_shows_an_external_axis_source_client_and_counters_in_text_and_json) {
  auto st = FakeHandler::sample_status();
  auto& x = st.axes[0].exchange;
  x.active = true;
  x.path = "/dev/shm/hdtorque.default.joint1";
  x.source = "held";
  x.client_pid = 4711;
  x.to_held = 2;
  x.to_safe = 1;
  x.to_external = 3;
  x.accepted = 1234;
  x.rejected = {{"torn", 0}, {"non_finite", 5}, {"over_limit", 7}};
  const std::string text = render_status_text(st);
  EXPECT_NE(text.find("exchange /dev/shm/hdtorque.default.joint1: source held, client pid 4711, to_held 2, "
                      "to_safe 1, to_external 3, accepted 1234, rejected torn 0 non_finite 5 over_limit 7"),
            std::string::npos)
      << text;
  EXPECT_EQ(text.find("exchange", text.find("axis 1 ")), std::string::npos) << "axis 1 has no exchange:\n" << text;
  const std::string json = render_status_json(st);
  const std::string check =
      "import json,sys\n"
      "d=json.load(sys.stdin)\n"
      "x=d['axes'][0]['exchange']\n"
      "assert x['source']=='held' and x['client_pid']==4711 and x['to_held']==2 and x['to_safe']==1, x\n"
      "assert x['to_external']==3 and x['accepted']==1234 and x['rejected']['over_limit']==7, x\n"
      "assert d['axes'][1]['exchange'] is None\n"
      "print('ok')\n";
  auto r = run_program({"/usr/bin/python3", "-c", check}, std::nullopt, std::nullopt, json);
  EXPECT_EQ(r.exit_code, 0) << r.err << "\n" << json;
}

TEST(ControlProtocol, afc_save_takes_an_optional_absolute_file_and_an_axis) {
  auto s = parse_as<AfcCommand>("afc save");
  EXPECT_EQ(s.action, AfcAction::save);
  EXPECT_TRUE(s.file.empty());
  EXPECT_FALSE(s.axis.has_value());
  s = parse_as<AfcCommand>("afc save /var/lib/hdtorque/j1.afcmap axis=1");
  EXPECT_EQ(s.action, AfcAction::save);
  EXPECT_EQ(s.file, "/var/lib/hdtorque/j1.afcmap");
  EXPECT_EQ(s.axis.value_or(-1), 1);
  EXPECT_NE(parse_error("afc save relative.afcmap").message.find("absolute path"), std::string::npos);
  EXPECT_NE(parse_error("afc save kind=dob").message.find("kind"), std::string::npos);
  parse_error("afc save /a /b");
  parse_error("afc reset /a");
}
