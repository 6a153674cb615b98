// Discretisation, Butterworth design, biquads and delay line against independent references.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "daemon/control/filters.h"
#include "daemon/design/lti.h"

using namespace hdtorque::control;

namespace {

struct Row {
  double ts, f, cre, cim, bre, bim;
  std::string model;
};

std::vector<Row> read_oracle() {
  std::ifstream in(std::string(HDT_TEST_DATA_DIR) + "/frequency-responses.csv");
  std::vector<Row> rows;
  std::string line;
  bool header = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      header = true;
      continue;
    }
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> c;
    while (std::getline(ss, cell, ',')) c.push_back(cell);
    if (c.size() != 7) continue;
    rows.push_back({std::stod(c[0]), std::stod(c[2]), std::stod(c[3]), std::stod(c[4]), std::stod(c[5]), std::stod(c[6]), c[1]});
  }
  return rows;
}

Zpk analog_model(const std::string& m) {
  const Zpk p = to_zpk(paper_plant_model());
  const Zpk qim = imc_filter(200.0, 4);
  const Zpk qdo = butterworth_lowpass(4, 2.0 * M_PI * 180.0);
  if (m == "P") return p;
  if (m == "Qim") return qim;
  if (m == "Qim_Pinv") return series(qim, inverse(p));
  if (m == "Qdo" || m == "Qdo_prewarped") return qdo;
  if (m == "Qdo_Pinv") return series(qdo, inverse(p));
  throw std::runtime_error("unknown model " + m);
}

}  // namespace

TEST(Discretisation, bilinear_biquads_match_scipy_oracle_within_1e_6_at_1ms_and_0p1024ms) {
  const auto rows = read_oracle();
  ASSERT_GE(rows.size(), 100u);
  double worst_c = 0.0, worst_d = 0.0;
  std::map<double, int> per_ts;
  for (const auto& r : rows) {
    const Zpk a = analog_model(r.model);
    const double w = 2.0 * M_PI * r.f;
    const cplx ref_c(r.cre, r.cim), ref_d(r.bre, r.bim);
    const cplx hc = freq_response(a, w);
    const double prewarp = r.model == "Qdo_prewarped" ? 2.0 * M_PI * 180.0 : 0.0;
    const SosCascade sos = discretise(a, r.ts, prewarp);
    const cplx hd = freq_response(sos, w, r.ts);
    const double ec = std::abs(hc - ref_c) / std::abs(ref_c);
    const double ed = std::abs(hd - ref_d) / std::abs(ref_d);
    EXPECT_LE(ec, 1e-6) << r.model << " continuous at " << r.f << " Hz";
    EXPECT_LE(ed, 1e-6) << r.model << " Ts=" << r.ts << " at " << r.f << " Hz";
    worst_c = std::max(worst_c, ec);
    worst_d = std::max(worst_d, ed);
    ++per_ts[r.ts];
  }
  EXPECT_EQ(per_ts.size(), 2u);  // both sample periods were checked
  RecordProperty("worst_relative_error_continuous", std::to_string(worst_c));
  RecordProperty("worst_relative_error_discrete", std::to_string(worst_d));
  std::printf("worst relative error: continuous %.3g, bilinear %.3g\n", worst_c, worst_d);
}

TEST(Discretisation, fourth_order_models_become_two_biquads) {
  const Zpk p = to_zpk(paper_plant_model());
  EXPECT_EQ(discretise(p, 1e-3).count, 2u);
  EXPECT_EQ(discretise(series(imc_filter(200.0, 4), inverse(p)), 1e-3).count, 2u);
}

TEST(Butterworth, is_minus_3dB_at_cutoff_analog_and_prewarped_discrete) {
  for (int n = 1; n <= 8; ++n) {
    const double wc = 2.0 * M_PI * 180.0;
    const Zpk b = butterworth_lowpass(n, wc);
    EXPECT_NEAR(std::abs(freq_response(b, wc)), 1.0 / std::sqrt(2.0), 1e-12) << n;
    EXPECT_NEAR(std::abs(freq_response(b, 0.0)), 1.0, 1e-12) << n;
    // Monotone: -3n dB per octave far above the cut-off.
    EXPECT_LT(std::abs(freq_response(b, 2.0 * wc)), std::abs(freq_response(b, wc)));
    for (double T : {1e-3, 0.1024e-3}) {
      const SosCascade d = discretise(b, T, wc);
      EXPECT_NEAR(std::abs(freq_response(d, wc, T)), 1.0 / std::sqrt(2.0), 1e-9) << n << " T=" << T;
    }
  }
  // Without pre-warping the discrete cut-off moves down at 1 ms (180 Hz is 36 % of Nyquist).
  const Zpk b4 = butterworth_lowpass(4, 2.0 * M_PI * 180.0);
  EXPECT_LT(std::abs(freq_response(discretise(b4, 1e-3), 2.0 * M_PI * 180.0, 1e-3)), 0.69);
}

TEST(Design, rejects_improper_unstable_and_above_nyquist_models) {
  EXPECT_THROW(to_zpk({{1.0, 0.0, 0.0}, {1.0, 1.0}}), DesignError);            // improper
  EXPECT_THROW(to_zpk({{1.0}, {1.0, -1.0}}), DesignError);                       // unstable
  EXPECT_THROW(to_zpk({{1.0}, {1.0, 0.0, 4.0}}), DesignError);                  // marginal
  EXPECT_THROW(to_zpk({{1.0}, {1.0, std::nan("")}}), DesignError);              // non-finite
  EXPECT_THROW(inverse(to_zpk({{1.0, -1.0}, {1.0, 2.0, 1.0}})), DesignError);  // non-minimum phase
  EXPECT_THROW(bilinear(butterworth_lowpass(4, 2.0 * M_PI * 600.0), 1e-3, 2.0 * M_PI * 600.0), DesignError);
  try {
    to_zpk({{1.0}, {1.0, -1.0}});
  } catch (const DesignError& e) {
    EXPECT_EQ(e.field(), "den");
    EXPECT_NE(std::string(e.what()).find("unstable"), std::string::npos);
  }
}

TEST(SosFilter, step_response_settles_at_dc_gain_and_reset_gives_steady_state) {
  const Zpk p = to_zpk(paper_plant_model());
  SosFilter f(discretise(p, 1e-3));
  double y = 0.0;
  for (int k = 0; k < 2000; ++k) y = f.step(1.0);
  EXPECT_NEAR(y, 4.83e10 / 4.84e10, 1e-9);
  EXPECT_NEAR(f.dc_gain(), 4.83e10 / 4.84e10, 1e-12);
  SosFilter g(discretise(p, 1e-3));
  g.reset(2.0);
  EXPECT_NEAR(g.step(2.0), 2.0 * 4.83e10 / 4.84e10, 1e-9);
}

TEST(DelayLine, integer_and_half_cycle_delays) {
  DelayLine d2(2.0);
  std::vector<double> out;
  for (int k = 0; k < 6; ++k) out.push_back(d2.step(k + 1.0));
  EXPECT_EQ(out, (std::vector<double>{0, 0, 1, 2, 3, 4}));
  DelayLine d15(1.5);
  std::vector<double> peeked;
  for (int k = 0; k < 5; ++k) {
    peeked.push_back(d15.peek());
    d15.push(k + 1.0);
  }
  // y[k] = (x[k-1] + x[k-2]) / 2
  EXPECT_EQ(peeked, (std::vector<double>{0, 0.5, 1.5, 2.5, 3.5}));
}
