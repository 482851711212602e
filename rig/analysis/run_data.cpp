#include "run_data.hpp"

#include <cmath>
#include <stdexcept>

#include "fogrig/rig/plan_loader.hpp"

namespace fogrig::rig::analysis {

namespace detail {

void bad_request(const std::string& message) {
  throw AnalysisError(AnalysisError::Kind::bad_request, message);
}
void unusable(const std::string& message) {
  throw AnalysisError(AnalysisError::Kind::unusable_data, message);
}

std::string run_name(store::RunId run) {
  return "run " + std::to_string(run);
}

store::RunInfo require_run(store::RunStore& store, store::RunId run) {
  if (!store.has_run(run))
    bad_request("no " + run_name(run) + " in '" + store.path() + "' (see `fogrig runs`)");
  return store.run(run);
}

double run_rate_hz(const store::RunInfo& info) {
  if (!(info.gyro_rate_hz > 0.0))
    unusable(run_name(info.run_id) + ": no gyro sample rate recorded (gyro_rate_hz = " +
             std::to_string(info.gyro_rate_hz) + ")");
  return info.gyro_rate_hz;
}

void require_filter(store::RunStore& store, store::RunId run, const std::string& label) {
  std::string known;
  for (const auto& f : store.filters(run)) {
    if (f.filter == label) return;
    known.append(known.empty() ? "" : ", ").append(f.filter);
  }
  bad_request(run_name(run) + " has no filter '" + label +
              "' (its filters: " + (known.empty() ? std::string("none") : known) + ")");
}

double earth_rate_dps(const plan::Mounting& m) {
  return plan::earth_rate_along_input_dps(m);
}

bool constant_rate_segment(const store::Segment& s) {
  return s.input_axis_rate_dps.has_value() &&
         (s.kind == "rate" || s.kind == "rest" || s.kind == "dwell" || s.kind == "wait");
}

std::vector<double> step_accels(const store::RunInfo& info) {
  if (info.plan_text.empty()) return {};
  plan::LoadOptions lo;
  lo.check_filter = nullptr;  // the plan was checked before the run; only its steps are needed
  plan::LoadResult lr;
  try {
    lr = plan::parse_plan(info.plan_text, info.plan_path, lo);
  } catch (const std::exception&) {
    return {};
  }
  if (!lr.plan) return {};
  std::vector<double> a;
  double last = 0.0;  // dwells and waits keep the last ramp's acceleration
  for (const auto& st : lr.plan->steps) {
    if (st.accel.value > 0.0) last = st.accel.value;
    a.push_back(last);
  }
  return a;
}

nlohmann::ordered_json opt(const std::optional<double>& v) {
  return v && std::isfinite(*v) ? nlohmann::ordered_json(*v) : nlohmann::ordered_json(nullptr);
}
nlohmann::ordered_json num(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

}  // namespace detail

plan::Mounting run_mounting(store::RunStore& store, store::RunId run) {
  const store::RunInfo info = detail::require_run(store, run);
  plan::Mounting m;
  const auto dj = nlohmann::json::parse(info.devices_json, nullptr, false);
  if (dj.is_object() && dj.contains("mounting") && dj["mounting"].is_object()) {
    const auto& mj = dj["mounting"];
    m.input_axis = mj.value("input_axis", 1);
    m.polarity = mj.value("polarity", 1) < 0 ? -1 : 1;
    m.latitude_deg = mj.value("latitude_deg", 0.0);
    const std::string o = mj.value("orientation", std::string("up"));
    using plan::Direction;
    for (Direction d : {Direction::up, Direction::down, Direction::north, Direction::south,
                        Direction::east, Direction::west})
      if (o == plan::to_string(d)) m.orientation = d;
    return m;
  }
  if (!info.plan_text.empty()) {
    plan::LoadOptions lo;
    lo.check_filter = nullptr;
    try {
      const auto lr = plan::parse_plan(info.plan_text, info.plan_path, lo);
      if (lr.plan) return lr.plan->mounting;
    } catch (const std::exception&) {
    }
  }
  return m;
}

std::optional<store::RunId> parse_run_ref(const std::string& text) {
  std::string s = text;
  if (s.rfind("run:", 0) == 0) s = s.substr(4);
  if (s.empty() || s.size() > 18) return std::nullopt;
  for (char c : s)
    if (c < '0' || c > '9') return std::nullopt;
  return std::stoll(s);
}

std::vector<store::RunId> campaign_runs(store::RunStore& store, const std::string& campaign) {
  std::vector<store::RunId> ids;
  for (const auto& r : store.list_runs())
    if (r.campaign == campaign) ids.push_back(r.run_id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace fogrig::rig::analysis
