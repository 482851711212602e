// Plans: valid ones expand as expected; each kind of error is reported at its line and column.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "fogrig/rig/plan_loader.hpp"
#include "fogrig/rig/plan_timeline.hpp"
#include "process.hpp"

namespace plan = fogrig::rig::plan;

namespace {

// A minimal valid head: 17 lines; the tests' step text starts on line kHeadLines + 1.
const std::string kHead =
    "name = \"t\"\n"                      // 1
    "[devices.table]\n"                   // 2
    "tcp = \"127.0.0.1:1502\"\n"          // 3
    "[devices.gyro]\n"                    // 4
    "port = \"/dev/null\"\n"              // 5
    "rate_hz = 100\n"                     // 6
    "[mounting]\n"                        // 7
    "latitude_deg = 45.0\n"               // 8
    "[limits.axis1]\n"                    // 9
    "max_rate_dps = 100.0\n"              // 10
    "max_accel_dps2 = 50.0\n"             // 11
    "[limits.axis3]\n"                    // 12
    "max_rate_dps = 20.0\n"               // 13
    "max_accel_dps2 = 20.0\n"             // 14
    "cable_wrap_deg = [-360.0, 360.0]\n"  // 15
    "[defaults]\n"                        // 16
    "accel_dps2 = 50.0\n";                // 17
constexpr int kHeadLines = 17;

plan::LoadResult load(const std::string& tail, const plan::LoadOptions& o = {}) {
  return plan::parse_plan(kHead + tail, "t.toml", o);
}

// Top-level keys must come before the head's tables: `top` goes first, one line per key, and
// shifts the head and the tail down by its line count.
plan::LoadResult load_top(const std::string& top, const std::string& tail) {
  return plan::parse_plan(top + kHead + tail, "t.toml");
}
int lines_of(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

std::string dump(const plan::LoadResult& r) {
  std::string s;
  for (const auto& d : r.diagnostics) s += plan::format(d) + "\n";
  return s;
}

// The diagnostic at line/column whose message contains `what`.
bool has(const plan::LoadResult& r, int line, int column, const std::string& what,
         plan::Severity sev = plan::Severity::error) {
  return std::any_of(r.diagnostics.begin(), r.diagnostics.end(), [&](const plan::Diagnostic& d) {
    return d.severity == sev && d.where.line == line && (column == 0 || d.where.column == column) &&
           d.message.find(what) != std::string::npos;
  });
}

std::vector<double> rates(const plan::Plan& p) {
  std::vector<double> out;
  for (const auto& s : p.steps)
    if (s.kind == plan::StepKind::rate) out.push_back(s.rate.value);
  return out;
}

std::string experiment(const std::string& name) {
  return std::string(FOGRIG_SOURCE_DIR) + "/experiments/" + name;
}

}  // namespace

// ---- valid plans -----------------------------------------------------------------------------

TEST(PlanLoader, MinimalPlanLoadsWithDefaults) {
  const auto r = load("[[steps]]\nkind = \"rate\"\nrate_dps = 10\ndwell_s = 5\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& p = *r.plan;
  EXPECT_EQ(p.name, "t");
  EXPECT_EQ(p.campaign, "t");
  EXPECT_EQ(p.text, kHead + "[[steps]]\nkind = \"rate\"\nrate_dps = 10\ndwell_s = 5\n");
  EXPECT_EQ(p.devices.table.transport, plan::TableTransport::tcp);
  EXPECT_EQ(p.devices.table.host, "127.0.0.1");
  EXPECT_EQ(p.devices.table.port, 1502);
  EXPECT_EQ(p.devices.gyro.baud, 921600u);
  EXPECT_EQ(p.devices.gyro.link.rate_hz, 100.0);
  ASSERT_EQ(p.steps.size(), 1u);
  const auto& s = p.steps[0];
  EXPECT_EQ(s.kind, plan::StepKind::rate);
  EXPECT_EQ(s.axis, 1);  // the mounting's input axis by default
  EXPECT_EQ(s.rate.value, 10.0);
  EXPECT_EQ(s.accel.value, 50.0);  // from [defaults]
  EXPECT_EQ(s.settle.criterion, plan::SettleCriterion::at_rate);
  EXPECT_EQ(s.dwell.count(), 5.0);
  EXPECT_EQ(s.input_axis_rate.value, 10.0);
  EXPECT_EQ(s.where.line, kHeadLines + 1);
}

// [interlocks] gap_max_ms and on_gap (issue 15 §3): defaults, values, and their checks.
TEST(PlanLoader, GapKeysHaveDefaultsValuesAndChecks) {
  const std::string step = "[[steps]]\nkind = \"rest\"\ndwell_s = 5\n";
  const auto d = load(step);
  ASSERT_TRUE(d.ok()) << dump(d);
  EXPECT_EQ(d.plan->interlocks.gap_max, std::chrono::milliseconds(2000));
  EXPECT_EQ(d.plan->interlocks.on_gap, plan::GapPolicy::continue_);
  EXPECT_NE(plan::devices_json(*d.plan).find("\"on_gap\":\"continue\""), std::string::npos);
  for (const auto& [text, want] :
       std::vector<std::pair<std::string, plan::GapPolicy>>{{"extend", plan::GapPolicy::extend},
                                                            {"repeat", plan::GapPolicy::repeat}}) {
    const auto r = load("[interlocks]\ngap_max_ms = 5000\non_gap = \"" + text + "\"\n" + step);
    ASSERT_TRUE(r.ok()) << dump(r);
    EXPECT_EQ(r.plan->interlocks.gap_max, std::chrono::milliseconds(5000));
    EXPECT_EQ(r.plan->interlocks.on_gap, want);
  }
  const auto bad = load("[interlocks]\ngap_max_ms = 0\non_gap = \"skip\"\n" + step);
  EXPECT_FALSE(bad.ok());
  EXPECT_TRUE(has(bad, kHeadLines + 2, 14, "'gap_max_ms' must be in 1..3600000")) << dump(bad);
  EXPECT_TRUE(has(bad, kHeadLines + 3, 10, "on_gap")) << dump(bad);
  // At or below the gyro's stall timeout (250 ms by default) every stall is a long one.
  const auto warn = load("[interlocks]\ngap_max_ms = 200\n" + step);
  EXPECT_TRUE(warn.ok()) << dump(warn);
  EXPECT_TRUE(has(warn, kHeadLines + 2, 14, "not above devices.gyro.stall_timeout_ms = 250",
                  plan::Severity::warning))
      << dump(warn);
}

TEST(PlanLoader, LadderMirroredAlternatingWithRests) {
  const auto r = load(
      "[[steps]]\nkind = \"ladder\"\nrates_dps = [0, 5, 10]\nmirror = true\nalternate = true\n"
      "dwell_s = [3, 4, 5]\nsettle_s = 1\nrest_s = 2\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& p = *r.plan;
  // 0 is not mirrored: 0, +5, -5, +10, -10, each followed by a rest.
  ASSERT_EQ(p.steps.size(), 10u);
  EXPECT_EQ(rates(p), (std::vector<double>{0, 5, -5, 10, -10}));
  EXPECT_EQ(p.steps[1].kind, plan::StepKind::rest);
  EXPECT_EQ(p.steps[1].dwell.count(), 2.0);
  EXPECT_EQ(p.steps[2].dwell.count(), 4.0);  // +5 uses rates_dps[1]'s dwell
  EXPECT_EQ(p.steps[4].dwell.count(), 4.0);  // and so does -5
  EXPECT_EQ(p.steps[8].dwell.count(), 5.0);
  EXPECT_EQ(p.steps[2].settle.hold.count(), 1.0);
  EXPECT_NE(p.steps[4].origin.find("ladder rung 3/5"), std::string::npos) << p.steps[4].origin;
  // Rungs point at their value in rates_dps: line 3 of the step, column of "5".
  EXPECT_EQ(p.steps[2].where.line, kHeadLines + 3);
  EXPECT_EQ(p.steps[2].where.column, 17);
}

TEST(PlanLoader, LadderMirroredInOrder) {
  const auto r =
      load("[[steps]]\nkind = \"ladder\"\nrates_dps = [1, 2]\nmirror = true\ndwell_s = 1\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  EXPECT_EQ(rates(*r.plan), (std::vector<double>{1, 2, -1, -2}));
}

TEST(PlanLoader, RepeatNestsAndNamesItsOrigin) {
  const auto r = load(
      "[[steps]]\nkind = \"repeat\"\ncount = 3\n"
      "  [[steps.steps]]\n  kind = \"rest\"\n  dwell_s = 1\n"
      "  [[steps.steps]]\n  kind = \"repeat\"\n  count = 2\n"
      "    [[steps.steps.steps]]\n    kind = \"rate\"\n    rate_dps = 7\n    dwell_s = 1\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& p = *r.plan;
  ASSERT_EQ(p.steps.size(), 9u);  // 3 x (rest + 2 x rate)
  EXPECT_EQ(p.steps[0].kind, plan::StepKind::rest);
  EXPECT_EQ(p.steps[1].kind, plan::StepKind::rate);
  EXPECT_EQ(p.steps[2].kind, plan::StepKind::rate);
  EXPECT_EQ(p.steps[3].kind, plan::StepKind::rest);
  EXPECT_EQ(p.steps[5].origin, "step 1.2.1; step 1.2 repeat 2/2; step 1 repeat 2/3");
}

TEST(PlanLoader, EveryStepKind) {
  const auto r = load(
      "[[steps]]\nkind = \"position\"\naxis = 3\nposition_deg = 90\nslew_dps = 10\naccel_dps2 = "
      "10\ndwell_s = 2\n"
      "[[steps]]\nkind = \"position\"\naxis = 3\nmove_deg = -45\nslew_dps = 10\naccel_dps2 = "
      "10\ndwell_s = 2\n"
      "[[steps]]\nkind = \"sine\"\namplitude_deg = 2\nfrequency_hz = 0.5\ncycles = "
      "4\nsettle_cycles = 1\n"
      "[[steps]]\nkind = \"dwell\"\ndwell_s = 3\n"
      "[[steps]]\nkind = \"wait\"\nuntil = \"time\"\nduration_s = 4\n"
      "[[steps]]\nkind = \"wait\"\nuntil = \"temperature\"\ntemperature_c = 30\ntimeout_s = 900\n"
      "on_timeout = \"continue\"\n"
      "[[steps]]\nkind = \"rate\"\nrate_dps = 20\nsettle = \"none\"\ndwell_s = 0\n"
      "[[steps]]\nkind = \"wait\"\nuntil = \"at_rate\"\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& s = r.plan->steps;
  ASSERT_EQ(s.size(), 8u);
  EXPECT_EQ(s[0].kind, plan::StepKind::position);
  EXPECT_FALSE(s[0].relative);
  EXPECT_EQ(s[0].settle.criterion, plan::SettleCriterion::in_position);
  EXPECT_TRUE(s[1].relative);
  EXPECT_EQ(s[1].position.value, -45.0);
  EXPECT_EQ(s[2].sine.cycles, 4u);
  EXPECT_EQ(s[2].sine.settle_cycles, 1u);
  EXPECT_EQ(s[3].kind, plan::StepKind::dwell);
  EXPECT_EQ(s[4].wait.until, plan::WaitUntil::time);
  EXPECT_EQ(s[5].wait.until, plan::WaitUntil::temperature);
  EXPECT_TRUE(s[5].wait.continue_on_timeout);
  EXPECT_EQ(s[7].wait.until, plan::WaitUntil::at_rate);
  EXPECT_EQ(s[7].axis, 1);
  EXPECT_EQ(s[7].input_axis_rate.value, 20.0);  // still commanded from step 7
  const auto tl = plan::compute_timeline(*r.plan);
  EXPECT_DOUBLE_EQ(tl.steps[2].motion.count(), 2.0);  // one settle cycle at 0.5 Hz
  EXPECT_DOUBLE_EQ(tl.steps[2].dwell.count(), 8.0);
  EXPECT_DOUBLE_EQ(tl.steps[7].duration.count(), 0.4 + 0.5);  // the rest of the ramp + settle
  EXPECT_NEAR(tl.steps[1].positions[2].min_deg, 45.0, 1e-9);
  EXPECT_NEAR(tl.steps[1].positions[2].max_deg, 90.0, 1e-9);
}

TEST(PlanLoader, InlineStepTablesWork) {
  const std::string top =
      "steps = [\n  {kind = \"rate\", rate_dps = 3, dwell_s = 1},\n  {kind = \"rest\", dwell_s = "
      "2},\n]\n";
  const auto r = load_top(top, "");
  ASSERT_TRUE(r.ok()) << dump(r);
  ASSERT_EQ(r.plan->steps.size(), 2u);
  EXPECT_EQ(r.plan->steps[1].where.line, 3);
  EXPECT_EQ(r.plan->steps[1].where.column, 3);
}

TEST(PlanLoader, FiltersAsNamesOrTablesWithTextParameters) {
  const auto r = load_top(
      "filters = [\"ckf\", {type = \"dfakf\", label = \"dfakf-n5\", params = {window = 5, "
      "chi2_alpha = 0.5, "
      "deterministic_weights = true, model = \"dynamic\"}}]\n",
      "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& f = r.plan->filters;
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].label, "ckf");
  EXPECT_EQ(f[0].type, "ckf");
  EXPECT_EQ(f[1].label, "dfakf-n5");
  EXPECT_EQ(f[1].params.at("window"), "5");
  EXPECT_EQ(f[1].params.at("chi2_alpha"), "0.5");
  EXPECT_EQ(f[1].params.at("deterministic_weights"), "true");
  EXPECT_EQ(f[1].params.at("model"), "dynamic");
  EXPECT_EQ(f[1].param_where.at("window").line, 1);
}

TEST(PlanLoader, FilterHookErrorsLandOnTheParameter) {
  plan::LoadOptions o;
  std::vector<std::string> seen;
  o.check_filter = [&](const plan::FilterSpec& f, double) {
    seen.push_back(f.label);
    std::vector<plan::ParamIssue> issues;
    if (f.params.count("windw"))
      issues.push_back({"windw", "unknown parameter; did you mean 'window'?"});
    return issues;
  };
  const auto r = load(
      "[[filters]]\ntype = \"dfakf\"\n[filters.params]\nwindw = 5\n[[steps]]\nkind = "
      "\"rest\"\ndwell_s = 1\n",
      o);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(seen, std::vector<std::string>{"dfakf"});
  EXPECT_TRUE(has(r, kHeadLines + 4, 9, "'windw': unknown parameter")) << dump(r);
}

TEST(PlanLoader, FilterParametersAreCheckedByTheRegistry) {
  const auto r = load(
      "[[filters]]\ntype = \"dfakf\"\nparams = {windw = 5, ar_fit_samples = \"many\", model = "
      "\"dynamic\"}\n"
      "[[filters]]\ntype = \"ckf\"\nlabel = \"ckf2\"\nparams = {fs_hz = 50}\n"
      "[[filters]]\ntype = \"ckf\"\nparams = {model = \"static\", ar_fit_samples = 1000}\n"
      "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  EXPECT_TRUE(has(r, kHeadLines + 3, 19, "'windw': unknown parameter; did you mean 'window'?"))
      << dump(r);
  EXPECT_TRUE(
      has(r, kHeadLines + 3, 39, "'ar_fit_samples': expected a non-negative integer, got 'many'"))
      << dump(r);
  EXPECT_TRUE(
      has(r, kHeadLines + 7, 19, "the runner sets fs_hz from devices.gyro.rate_hz (100 Hz)"))
      << dump(r);
  EXPECT_EQ(r.error_count(), 3u) << dump(r);  // the third filter is fine
}

TEST(PlanLoader, ShippedPlansAreValidAndExpandAsDesigned) {
  for (const char* name :
       {"demo.toml", "demo-cskf.toml", "paper-static.toml", "paper-dynamic-100hz.toml",
        "paper-dynamic-200hz.toml", "ieee952-scale-factor.toml", "ieee952-bias.toml"}) {
    const auto r = plan::load_plan_file(experiment(name));
    EXPECT_TRUE(r.ok()) << name << "\n" << dump(r);
    EXPECT_EQ(r.error_count(), 0u) << name;
  }
}

// Issue 17: demo.toml's steps with dwell_s = 20, filters labelled exactly ckf and cskf.
TEST(PlanLoader, DemoCskfIsTheDemosStepsWith20SecondDwellsAndCkfBesideCskf) {
  const auto r = plan::load_plan_file(experiment("demo-cskf.toml"));
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto d = plan::load_plan_file(experiment("demo.toml"));
  ASSERT_TRUE(d.ok()) << dump(d);
  const auto& p = *r.plan;
  EXPECT_EQ(rates(p), rates(*d.plan));
  ASSERT_EQ(p.steps.size(), d.plan->steps.size());
  for (std::size_t i = 0; i < p.steps.size(); ++i) {
    EXPECT_EQ(p.steps[i].kind, d.plan->steps[i].kind) << i;
    EXPECT_EQ(p.steps[i].dwell.count(), 20.0) << i;
  }
  ASSERT_EQ(p.filters.size(), 2u);
  EXPECT_EQ(p.filters[0].label, "ckf");
  EXPECT_EQ(p.filters[0].type, "ckf");
  EXPECT_EQ(p.filters[1].label, "cskf");
  EXPECT_EQ(p.filters[1].type, "cskf");
  for (const auto& f : p.filters)
    EXPECT_LT(std::stod(f.params.at("ar_fit_samples")) / p.devices.gyro.link.rate_hz,
              p.steps.front().dwell.count())
        << f.label;
}

TEST(PlanLoader, DemoIsAboutAMinuteAndItsFirstSegmentCoversTheArFit) {
  const auto r = plan::load_plan_file(experiment("demo.toml"));
  ASSERT_TRUE(r.ok()) << dump(r);
  const auto& p = *r.plan;
  const auto tl = plan::compute_timeline(p);
  EXPECT_GT(tl.total.count(), 50.0);
  EXPECT_LT(tl.total.count(), 70.0);
  EXPECT_EQ(rates(p), (std::vector<double>{10, -10, 20, -20, 50, -50}));
  ASSERT_FALSE(p.filters.empty());
  for (const auto& f : p.filters) {
    const double fit = std::stod(f.params.at("ar_fit_samples"));
    EXPECT_LT(fit / p.devices.gyro.link.rate_hz, p.steps.front().dwell.count()) << f.label;
  }
  EXPECT_EQ(p.devices.profile_path, experiment("benches/lab.toml"));
  EXPECT_FALSE(p.devices.profile_text.empty());
}

TEST(PlanLoader, PaperDynamicPlansFollowTables2And3) {
  const auto t2 = plan::load_plan_file(experiment("paper-dynamic-100hz.toml"));
  ASSERT_TRUE(t2.ok()) << dump(t2);
  EXPECT_EQ(rates(*t2.plan),
            (std::vector<double>{50, 20, 10, 8, 6, 4, 2, 0, 0, -2, -4, -6, -8, -10, -20, -50}));
  EXPECT_EQ(t2.plan->devices.gyro.link.rate_hz, 100.0);
  EXPECT_GE(t2.plan->steps.front().dwell.count(), 61.0);  // AR fit on 6000 differences
  for (const auto& s : t2.plan->steps) {
    EXPECT_GE(s.dwell.count(), 20.0);
    EXPECT_GE(s.accel.value, 50.0);
    EXPECT_LE(s.accel.value, 100.0);
  }
  EXPECT_EQ(t2.plan->filters_start, plan::FilterStart::first_dwell);

  const auto t3 = plan::load_plan_file(experiment("paper-dynamic-200hz.toml"));
  ASSERT_TRUE(t3.ok()) << dump(t3);
  std::vector<double> want{0};
  for (double m : {2, 4, 6, 8, 10, 20, 50, 80, 100, 150, 180, 200}) {
    want.push_back(-m);
    want.push_back(m);
  }
  want.push_back(0);
  EXPECT_EQ(rates(*t3.plan), want);
  EXPECT_EQ(t3.plan->devices.gyro.link.rate_hz, 200.0);
  EXPECT_EQ(t3.warning_count(), 1u) << dump(t3);  // 200 Hz is not a DSP-1760 rate
}

TEST(PlanLoader, StaticAndIeeePlans) {
  const auto st = plan::load_plan_file(experiment("paper-static.toml"));
  ASSERT_TRUE(st.ok()) << dump(st);
  ASSERT_EQ(st.plan->steps.size(), 1u);
  EXPECT_EQ(st.plan->steps[0].dwell.count(), 3 * 3600.0);
  EXPECT_EQ(st.plan->devices.gyro.link.rate_hz, 100.0);
  for (const auto& f : st.plan->filters) EXPECT_EQ(f.params.at("model"), "static");

  const auto sf = plan::load_plan_file(experiment("ieee952-scale-factor.toml"));
  ASSERT_TRUE(sf.ok()) << dump(sf);
  const auto& steps = sf.plan->steps;
  ASSERT_EQ(steps.size(), 3u * (1 + 16 * 2));
  std::vector<double> one{1, -1, 2, -2, 5, -5, 10, -10, 20, -20, 50, -50, 100, -100, 200, -200};
  std::vector<double> all;
  for (int i = 0; i < 3; ++i) all.insert(all.end(), one.begin(), one.end());
  EXPECT_EQ(rates(*sf.plan), all);
  for (std::size_t i = 0; i + 1 < steps.size(); ++i) {
    if (steps[i].kind == plan::StepKind::rate) {
      EXPECT_EQ(steps[i + 1].kind, plan::StepKind::rest) << i;
    }
  }

  const auto bias = plan::load_plan_file(experiment("ieee952-bias.toml"));
  ASSERT_TRUE(bias.ok()) << dump(bias);
  EXPECT_EQ(bias.plan->steps.back().dwell.count(), 3600.0);
}

// ---- errors, each at its place ---------------------------------------------------------------

TEST(PlanErrors, SyntaxErrorHasTheParserPosition) {
  const auto r = plan::parse_plan("a = 1\nb = [1,\nc = 2\n", "bad.toml");
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.plan.has_value());
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_EQ(r.diagnostics[0].where.file, "bad.toml");
  EXPECT_EQ(r.diagnostics[0].where.line, 3);
  EXPECT_GT(r.diagnostics[0].where.column, 0);
}

TEST(PlanErrors, UnknownKeysSuggestTheNearestKnownOne) {
  const std::string top = "campaing = \"x\"\n";
  const auto r = load_top(top, "[[steps]]\nkind = \"rate\"\nrate = 10\ndwel_s = 5\n");
  EXPECT_FALSE(r.ok());
  const int base = lines_of(top) + kHeadLines;
  EXPECT_TRUE(has(r, 1, 1, "plan: unknown key 'campaing'; did you mean 'campaign'?")) << dump(r);
  EXPECT_TRUE(has(r, base + 3, 1, "unknown key 'rate'; did you mean 'rate_dps'?")) << dump(r);
  EXPECT_TRUE(has(r, base + 4, 1, "unknown key 'dwel_s'; did you mean 'dwell_s'?")) << dump(r);
  std::string head = kHead;
  head.replace(head.find("\naccel_dps2 = 50.0") + 1, 0, "acel_dps2 = 1\n");  // line 17
  const auto d = plan::parse_plan(head + "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n", "t.toml");
  EXPECT_TRUE(has(d, 17, 1, "defaults: unknown key 'acel_dps2'; did you mean 'accel_dps2'?"))
      << dump(d);
}

TEST(PlanErrors, WrongTypesNameTheKey) {
  const auto r = load("[[steps]]\nkind = \"rate\"\nrate_dps = \"fast\"\naxis = 1.0\ndwell_s = 1\n");
  EXPECT_TRUE(has(r, kHeadLines + 3, 12, "'rate_dps' must be a number, not a string")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 4, 8, "'axis' must be an integer, not a floating-point number"))
      << dump(r);
}

TEST(PlanErrors, MissingRequiredKeysPointAtTheTable) {
  const auto r = load("[[steps]]\nkind = \"rate\"\naccel_dps2 = 10\n");
  EXPECT_TRUE(has(r, kHeadLines + 1, 1, "missing required key 'rate_dps'")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 1, 1, "missing required key 'dwell_s'")) << dump(r);
  const auto m =
      plan::parse_plan("[[steps]]\nkind = \"rest\"\ndwell_s = 1\naccel_dps2 = 1\n", "m.toml");
  EXPECT_TRUE(has(m, 1, 1, "missing [mounting]")) << dump(m);
  EXPECT_TRUE(has(m, 1, 1, "missing [devices.table]")) << dump(m);
}

TEST(PlanErrors, UnknownKindAndChoiceSuggest) {
  const auto r = load(
      "[[steps]]\nkind = \"wiat\"\n[[steps]]\nkind = \"rate\"\nrate_dps = 1\ndwell_s = 1\nsettle = "
      "\"at-rate\"\n");
  EXPECT_TRUE(has(r, kHeadLines + 2, 8, "'kind' = \"wiat\" is not one of")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 2, 8, "did you mean 'wait'?")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 7, 10, "did you mean 'at_rate'?")) << dump(r);
}

TEST(PlanErrors, RatesAndAccelerationsAgainstLimits) {
  const auto r = load(
      "[[steps]]\nkind = \"rate\"\nrate_dps = 150\ndwell_s = 1\n"
      "[[steps]]\nkind = \"rate\"\nrate_dps = 10\naccel_dps2 = 80\ndwell_s = 1\n"
      "[[steps]]\nkind = \"ladder\"\nrates_dps = [10, -120]\ndwell_s = 1\n");
  EXPECT_TRUE(
      has(r, kHeadLines + 3, 12, "'rate_dps' = 150 deg/s exceeds axis 1's max_rate_dps = 100"))
      << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 8, 14, "'accel_dps2' = 80 exceeds axis 1's max_accel_dps2 = 50"))
      << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 12, 18, "rates_dps[1] = -120 deg/s exceeds")) << dump(r);
  EXPECT_EQ(r.error_count(), 3u) << dump(r);
}

TEST(PlanErrors, DefaultsOverTheLimitAreReportedAtTheStepThatUsesThem) {
  const auto r = plan::parse_plan(
      kHead + "[[steps]]\nkind = \"rate\"\naxis = 3\nrate_dps = 1\ndwell_s = 1\n", "t.toml");
  // [defaults] accel_dps2 = 50 is fine for axis 1 but over axis 3's 20.
  EXPECT_TRUE(
      has(r, kHeadLines + 1, 1, "'accel_dps2' = 50 (from [defaults], line 17) exceeds axis 3's"))
      << dump(r);
}

TEST(PlanErrors, ARestMustNotRampATurningAxisOverItsLimit) {
  // Axis 3 allows 20 deg/s^2; [defaults] gives 50: fine while axis 3 is still, not once it turns.
  const auto still = load("[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  EXPECT_TRUE(still.ok()) << dump(still);
  const auto turning = load(
      "[[steps]]\nkind = \"rate\"\naxis = 3\nrate_dps = 5\naccel_dps2 = 10\ndwell_s = 1\n"
      "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  EXPECT_TRUE(has(turning, kHeadLines + 7, 1,
                  "the rest ramps axis 3 down at 50 deg/s^2, over its max_accel_dps2 = 20"))
      << dump(turning);
}

TEST(PlanErrors, AxisWithoutLimitsIsAnError) {
  const auto r = load("[[steps]]\nkind = \"rate\"\naxis = 2\nrate_dps = 1\ndwell_s = 1\n");
  EXPECT_TRUE(has(r, kHeadLines + 3, 8, "axis 2 has no [limits.axis2]")) << dump(r);
}

TEST(PlanErrors, CableWrapIsCheckedOverTheWholeSequence) {
  // 10 deg/s for 20 s is 200 deg: fine once, but the second time passes +360.
  const std::string step =
      "[[steps]]\nkind = \"rate\"\naxis = 3\nrate_dps = 10\naccel_dps2 = 10\ndwell_s = 20\nsettle "
      "= \"none\"\n";
  const auto once = load(
      step + "[[steps]]\nkind = \"rate\"\naxis = 3\nrate_dps = 0\naccel_dps2 = 10\ndwell_s = 1\n");
  EXPECT_TRUE(once.ok()) << dump(once);
  const auto twice = load(
      "[[steps]]\nkind = \"repeat\"\ncount = 2\n  [[steps.steps]]\n  kind = \"rate\"\n  axis = 3\n"
      "  rate_dps = 10\n  accel_dps2 = 10\n  dwell_s = 20\n  settle = \"none\"\n"
      "  [[steps.steps]]\n  kind = \"rate\"\n  axis = 3\n  rate_dps = 0\n  accel_dps2 = 10\n"
      "  dwell_s = 1\n");
  EXPECT_FALSE(twice.ok());
  EXPECT_TRUE(
      has(twice, kHeadLines + 4, 3, "axis 3 has a cable wrap of [-360, 360] deg but may reach"))
      << dump(twice);
  EXPECT_TRUE(has(twice, kHeadLines + 4, 3, "step 3 of the expanded plan")) << dump(twice);
  EXPECT_EQ(twice.error_count(), 1u) << dump(twice);
}

TEST(PlanErrors, AbsolutePositionOutsideTheWrap) {
  const auto r = load(
      "[[steps]]\nkind = \"position\"\naxis = 3\nposition_deg = 400\nslew_dps = 20\naccel_dps2 = "
      "20\n"
      "dwell_s = 1\nsettle_timeout_s = 100\n");
  EXPECT_TRUE(
      has(r, kHeadLines + 1, 1, "axis 3 has a cable wrap of [-360, 360] deg but may reach 400 deg"))
      << dump(r);
}

TEST(PlanErrors, AtRateWaitShorterThanTheRamp) {
  // 0 -> 100 deg/s at 50 deg/s^2 is 2 s, plus the table's 0.5 s.
  const auto r = load(
      "[[steps]]\nkind = \"rate\"\nrate_dps = 100\nsettle = \"none\"\ndwell_s = 0\n"
      "[[steps]]\nkind = \"wait\"\nuntil = \"at_rate\"\ntimeout_s = 1\n");
  EXPECT_TRUE(has(r, kHeadLines + 6, 1, "timeout_s = 1 s is shorter than the remaining ramp"))
      << dump(r);
}

TEST(PlanErrors, PositionNeedsTheAxisAtRest) {
  const auto r = load(
      "[[steps]]\nkind = \"rate\"\nrate_dps = 10\ndwell_s = 1\n"
      "[[steps]]\nkind = \"position\"\nposition_deg = 90\nslew_dps = 10\ndwell_s = 1\n");
  EXPECT_TRUE(
      has(r, kHeadLines + 5, 1, "axis 1 is turning at 10 deg/s when this position step starts"))
      << dump(r);
}

TEST(PlanErrors, SineAgainstRateAndAccelerationLimits) {
  // 2*pi*2 Hz * 10 deg = 125.7 deg/s > 100; (2*pi*2)^2 * 10 = 1579 deg/s^2 > 50.
  const auto r =
      load("[[steps]]\nkind = \"sine\"\namplitude_deg = 10\nfrequency_hz = 2\ncycles = 3\n");
  EXPECT_TRUE(has(r, kHeadLines + 3, 17, "peak rate 2*pi*f*A = 125.664 deg/s exceeds")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 4, 16, "peak acceleration")) << dump(r);
}

TEST(PlanErrors, SettleTimeoutShorterThanTheRamp) {
  // 0 -> 100 deg/s at 50 deg/s^2 is a 2 s ramp plus 0.5 s table settle.
  const auto r =
      load("[[steps]]\nkind = \"rate\"\nrate_dps = 100\ndwell_s = 1\nsettle_timeout_s = 2\n");
  EXPECT_TRUE(has(r, kHeadLines + 1, 1, "settle_timeout_s = 2 s is shorter than the ramp (2 s)"))
      << dump(r);
}

TEST(PlanErrors, GyroLinkBudget) {
  const std::string head = kHead;
  std::string slow = head;
  slow.replace(slow.find("rate_hz = 100"), 13, "rate_hz = 1000\nbaud = 115200");
  const auto r = plan::parse_plan(slow + "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n", "t.toml");
  EXPECT_TRUE(has(r, 6, 11, "rate_hz = 1000 needs 360000 bit/s")) << dump(r);
  std::string odd = head;
  odd.replace(odd.find("rate_hz = 100"), 13, "rate_hz = 200");
  const auto w = plan::parse_plan(odd + "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n", "t.toml");
  EXPECT_TRUE(w.ok()) << dump(w);
  EXPECT_TRUE(has(w, 6, 11, "not a rate the DSP-1760 accepts", plan::Severity::warning)) << dump(w);
}

TEST(PlanErrors, FilterProblems) {
  const auto r = load(
      "[[filters]]\ntype = \"dfakff\"\n"
      "[[filters]]\ntype = \"ckf\"\n"
      "[[filters]]\ntype = \"ckf\"\n"
      "[[filters]]\ntype = \"dmakf\"\nparams = {window = [1, 2]}\n"
      "[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  EXPECT_TRUE(has(r, kHeadLines + 2, 8, "unknown filter 'dfakff'")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 2, 8, "did you mean 'dfakf'?")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 5, 1, "a filter labelled 'ckf' is already listed")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 9, 20, "'window' must be a single string, number or boolean"))
      << dump(r);
}

TEST(PlanErrors, GeneratorProblems) {
  const auto r = load(
      "[[steps]]\nkind = \"ladder\"\nrates_dps = [1, 2, 3]\ndwell_s = [1, 2]\n"
      "[[steps]]\nkind = \"repeat\"\ncount = 0\nsteps = [{kind = \"rest\", dwell_s = 1}]\n");
  EXPECT_TRUE(has(r, kHeadLines + 4, 11, "'dwell_s' has 2 entries but rates_dps has 3")) << dump(r);
  EXPECT_TRUE(has(r, kHeadLines + 7, 9, "'count' must be >= 1")) << dump(r);
}

TEST(PlanErrors, RunawayRepeatIsRefusedBeforeExpanding) {
  const auto r = load(
      "[[steps]]\nkind = \"repeat\"\ncount = 100000\n  [[steps.steps]]\n  kind = \"repeat\"\n  "
      "count = 100000\n"
      "  steps = [{kind = \"rest\", dwell_s = 1}]\n");
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(r.plan.has_value());
  EXPECT_NE(dump(r).find("more than the 100000 allowed"), std::string::npos) << dump(r);
}

TEST(PlanErrors, EveryErrorIsReportedNotJustTheFirst) {
  const auto r = load_top(
      "bogus = 1\n",
      "[[steps]]\nkind = \"rate\"\nrate_dps = 500\ndwell_s = -1\n[[steps]]\nkind = \"wait\"\n"
      "until = \"temperature\"\ntemperature_c = 25\n");
  // bogus key, rate over limit, negative dwell, temperature wait without timeout_s.
  EXPECT_EQ(r.error_count(), 4u) << dump(r);
  // In file order.
  for (std::size_t i = 1; i < r.diagnostics.size(); ++i)
    EXPECT_LE(r.diagnostics[i - 1].where.line, r.diagnostics[i].where.line);
}

TEST(PlanErrors, FormatIsFileLineColumn) {
  plan::Diagnostic d{plan::Severity::error, {"x.toml", 3, 7}, "boom"};
  EXPECT_EQ(plan::format(d), "x.toml:3:7: error: boom");
  d.severity = plan::Severity::warning;
  d.where.column = 0;
  EXPECT_EQ(plan::format(d), "x.toml:3: warning: boom");
}

// ---- device profiles and overrides -----------------------------------------------------------

TEST(PlanProfile, PlanKeysOverrideTheProfileAndProfileErrorsNameTheProfile) {
  fogrig::test::TempDir dir;
  fogrig::test::write_file(
      dir.file("bench.toml"),
      "[table]\ntcp = \"10.0.0.5:502\"\nunit_id = 3\n[gyro]\nport = \"/dev/ttyS9\"\n"
      "rate_hz = 1000\nbaudd = 5\n[limits.axis1]\nmax_rate_dps = 10\nmax_accel_dps2 = 10\n");
  fogrig::test::write_file(
      dir.file("plan.toml"),
      "[devices]\nprofile = \"bench.toml\"\n[devices.gyro]\nrate_hz = 100\n"
      "[mounting]\nlatitude_deg = 1\n[[steps]]\nkind = \"rest\"\naccel_dps2 = 5\ndwell_s = 1\n");
  const auto r = plan::load_plan_file(dir.file("plan.toml"));
  EXPECT_EQ(r.error_count(), 1u) << dump(r);
  EXPECT_TRUE(std::any_of(r.diagnostics.begin(), r.diagnostics.end(),
                          [&](const plan::Diagnostic& d) {
                            return d.where.file == dir.file("bench.toml") && d.where.line == 7 &&
                                   d.message.find("unknown key 'baudd'; did you mean 'baud'?") !=
                                       std::string::npos;
                          }))
      << dump(r);
  ASSERT_TRUE(r.plan);
  EXPECT_EQ(r.plan->devices.table.host, "10.0.0.5");
  EXPECT_EQ(r.plan->devices.table.unit_id, 3);
  EXPECT_EQ(r.plan->devices.gyro.port, "/dev/ttyS9");
  EXPECT_EQ(r.plan->devices.gyro.link.rate_hz, 100.0);  // the plan's
  EXPECT_EQ(r.plan->axis_limits(1).max_rate_dps, 10.0);
}

TEST(PlanProfile, MissingProfileIsAnErrorAtItsKey) {
  const auto r = plan::parse_plan("[devices]\nprofile = \"nope.toml\"\n", "/tmp/p.toml");
  EXPECT_TRUE(has(r, 2, 11, "cannot read the device profile '/tmp/nope.toml'")) << dump(r);
}

TEST(PlanOverrides, EndpointsAreReplacedAndChecked) {
  auto r = load("[[steps]]\nkind = \"rest\"\ndwell_s = 1\n");
  ASSERT_TRUE(r.ok());
  auto p = *r.plan;
  plan::EndpointOverrides o;
  o.table_tcp = "127.0.0.1:40123";
  o.gyro_port = "/tmp/fog";
  plan::apply_overrides(p, o);
  EXPECT_EQ(p.devices.table.port, 40123);
  EXPECT_EQ(p.devices.gyro.port, "/tmp/fog");
  plan::EndpointOverrides rtu;
  rtu.table_rtu = "/dev/pts/7";
  plan::apply_overrides(p, rtu);
  EXPECT_EQ(p.devices.table.transport, plan::TableTransport::rtu);
  EXPECT_EQ(p.devices.table.device, "/dev/pts/7");
  plan::EndpointOverrides bad;
  bad.table_tcp = "nohost";
  EXPECT_THROW(plan::apply_overrides(p, bad), std::invalid_argument);
  bad.table_tcp = "a:1";
  bad.table_rtu = "/dev/x";
  EXPECT_THROW(plan::apply_overrides(p, bad), std::invalid_argument);
  EXPECT_TRUE(plan::check_devices(p).empty());
  p.devices.gyro.link.rate_hz = 5000;
  plan::EndpointOverrides baud;
  baud.gyro_baud = 115200u;
  plan::apply_overrides(p, baud);
  const auto d = plan::check_devices(p);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d[0].severity, plan::Severity::error);
}

TEST(PlanOverrides, HostPortParsing) {
  EXPECT_EQ(plan::parse_host_port("127.0.0.1:502"),
            std::make_pair(std::string("127.0.0.1"), std::uint16_t{502}));
  EXPECT_EQ(plan::parse_host_port("[::1]:1502"),
            std::make_pair(std::string("::1"), std::uint16_t{1502}));
  EXPECT_FALSE(plan::parse_host_port("host:0"));
  EXPECT_FALSE(plan::parse_host_port("host:70000"));
  EXPECT_FALSE(plan::parse_host_port(":502"));
  EXPECT_FALSE(plan::parse_host_port("a:b:c"));
}

TEST(PlanModel, EarthRateAlongTheInputAxis) {
  plan::Mounting m;
  m.latitude_deg = 30.0;
  m.orientation = plan::Direction::up;
  EXPECT_NEAR(plan::earth_rate_along_input_dps(m) * 3600.0, 15.041067 * 0.5, 1e-9);
  m.orientation = plan::Direction::south;
  EXPECT_NEAR(plan::earth_rate_along_input_dps(m) * 3600.0, -15.041067 * std::sqrt(3.0) / 2.0,
              1e-9);
  m.orientation = plan::Direction::east;
  EXPECT_EQ(plan::earth_rate_along_input_dps(m), 0.0);
}
