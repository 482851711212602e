#include "fogrig/rig/plan_timeline.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace fogrig::rig::plan {
namespace {

constexpr int kAxes = protocols::turntable::kAxisCount;
constexpr double kPi = 3.14159265358979323846;

// One axis of the model: the rate ramps linearly toward the commanded target at the commanded
// acceleration, and the position integrates it. The position is an interval because waits of
// unknown length (criteria, temperature) make later positions uncertain.
struct Axis {
  double rate = 0.0;    // actual [deg/s]
  double target = 0.0;  // commanded [deg/s]
  double accel = 0.0;   // of the current/last ramp [deg/s^2]
  double lo = 0.0;      // possible positions now [deg]
  double hi = 0.0;
  PositionRange seen{};

  void include(double lo_deg, double hi_deg) {
    seen.min_deg = std::min(seen.min_deg, lo_deg);
    seen.max_deg = std::max(seen.max_deg, hi_deg);
  }
  [[nodiscard]] double ramp_time() const {
    return rate == target || accel <= 0.0 ? 0.0 : std::abs(target - rate) / accel;
  }
  // Displacement after t seconds from the current state (rate state unchanged).
  [[nodiscard]] double displacement(double t) const {
    const double tr = ramp_time();
    if (tr <= 0.0) return rate * t;
    const double dir = target > rate ? 1.0 : -1.0;
    if (t <= tr) return rate * t + 0.5 * dir * accel * t * t;
    return 0.5 * (rate + target) * tr + target * (t - tr);
  }
  // Smallest and largest displacement over [t0, t1]: at the ends, or where the rate crosses zero.
  [[nodiscard]] std::pair<double, double> displacement_range(double t0, double t1) const {
    double a = displacement(t0), b = displacement(t1);
    double mn = std::min(a, b), mx = std::max(a, b);
    const double tr = ramp_time();
    if (tr > 0.0 && (rate > 0.0) != (target > 0.0) && rate != 0.0) {
      const double tz = std::abs(rate) / accel;  // rate is 0 here
      if (tz > t0 && tz < t1 && tz < tr) {
        const double z = displacement(tz);
        mn = std::min(mn, z);
        mx = std::max(mx, z);
      }
    }
    return {mn, mx};
  }
  // Runs the model for `t` seconds exactly.
  void advance(double t) {
    if (t <= 0.0) return;
    const auto [mn, mx] = displacement_range(0.0, t);
    include(lo + mn, hi + mx);
    const double d = displacement(t);
    const double tr = ramp_time();
    if (t >= tr)
      rate = target;
    else
      rate += (target > rate ? 1.0 : -1.0) * accel * t;
    lo += d;
    hi += d;
  }
  // The step may last up to `extra` seconds longer than nominal: the position may end anywhere
  // the axis can reach in that time (the rate state stays the nominal one).
  void widen(double extra) {
    if (extra <= 0.0) return;
    const auto [mn, mx] = displacement_range(0.0, extra);
    include(lo + std::min(0.0, mn), hi + std::max(0.0, mx));
    lo += std::min(0.0, mn);
    hi += std::max(0.0, mx);
  }
  void command(double new_target, double new_accel) {
    target = new_target;
    if (new_accel > 0.0) accel = new_accel;
  }
};

// Trapezoidal (or triangular) move of `distance` at slew `v` and acceleration `a`.
double move_time(double distance, double v, double a) {
  distance = std::abs(distance);
  if (distance <= 0.0 || v <= 0.0 || a <= 0.0) return 0.0;
  if (distance >= v * v / a) return distance / v + v / a;
  return 2.0 * std::sqrt(distance / a);
}

std::string num(double v) {
  return format_number(v);
}

std::string signed_num(double v) {
  std::string s = v > 0.0 ? "+" : "";
  return s.append(num(v));
}

std::string seconds_text(Seconds s) {
  return num(s.count()) + " s";
}

std::string settle_text(const Settle& s) {
  std::string out;
  switch (s.criterion) {
    case SettleCriterion::at_rate:
      out = "settle AT_RATE";
      break;
    case SettleCriterion::in_position:
      out = "settle IN_POSITION";
      break;
    case SettleCriterion::time:
      return "settle " + seconds_text(s.hold);
    case SettleCriterion::none:
      return "no settle";
  }
  if (s.hold.count() > 0.0) out += " + " + seconds_text(s.hold);
  return out;
}

}  // namespace

Seconds Timeline::remaining(std::size_t index, Seconds elapsed_in_step) const {
  if (index >= steps.size()) return Seconds{0.0};
  const auto& s = steps[index];
  const double done =
      s.start.count() + std::clamp(elapsed_in_step.count(), 0.0, s.duration.count());
  return Seconds{std::max(0.0, total.count() - done)};
}

Timeline compute_timeline(const Plan& plan) {
  Timeline tl;
  std::array<Axis, kAxes> ax{};
  for (int i = 0; i < kAxes; ++i) {
    const double p = plan.limits[static_cast<std::size_t>(i)].start_position_deg;
    ax[static_cast<std::size_t>(i)].lo = ax[static_cast<std::size_t>(i)].hi = p;
    ax[static_cast<std::size_t>(i)].seen = {p, p};
  }
  const double table_settle = std::chrono::duration<double>(plan.devices.table.settle_time).count();
  double now = 0.0;
  double now_max = 0.0;
  for (const Step& st : plan.steps) {
    StepTiming t;
    t.start = Seconds{now};
    for (int i = 0; i < kAxes; ++i) {
      auto& a = ax[static_cast<std::size_t>(i)];
      t.rate_at_start_dps[static_cast<std::size_t>(i)] = a.rate;
      a.seen = {a.lo, a.hi};  // per-step ranges: reset, merged into the run's below
    }
    const std::size_t k =
        st.axis >= 1 && st.axis <= kAxes ? static_cast<std::size_t>(st.axis - 1) : 0;
    double motion = 0.0, settle = 0.0, dwell = st.dwell.count(), max_extra = 0.0;
    // Time from the command until the criterion holds, nominal and at its timeout.
    auto criterion = [&](double ramp) {
      switch (st.settle.criterion) {
        case SettleCriterion::at_rate:
        case SettleCriterion::in_position:
          motion = ramp;
          settle = table_settle + st.settle.hold.count();
          max_extra = std::max(0.0, st.settle.timeout.count() - (ramp + table_settle));
          break;
        case SettleCriterion::time:
          settle = st.settle.hold.count();
          break;
        case SettleCriterion::none:
          break;
      }
    };
    // Axes other than the one a position/sine step moves keep running as commanded.
    bool special_axis = false;
    double special_lo = 0.0, special_hi = 0.0, special_end_lo = 0.0, special_end_hi = 0.0;
    switch (st.kind) {
      case StepKind::rate:
        ax[k].command(st.rate.value, st.accel.value);
        criterion(ax[k].ramp_time());
        break;
      case StepKind::rest: {
        double ramp = 0.0;
        for (auto& a : ax) {
          a.command(0.0, st.accel.value);
          ramp = std::max(ramp, a.ramp_time());
        }
        criterion(ramp);
        break;
      }
      case StepKind::position: {
        const double from = 0.5 * (ax[k].lo + ax[k].hi);
        const double to = st.relative ? from + st.position.value : st.position.value;
        criterion(move_time(to - from, std::abs(st.rate.value), st.accel.value));
        special_axis = true;
        special_end_lo = st.relative ? ax[k].lo + st.position.value : to;
        special_end_hi = st.relative ? ax[k].hi + st.position.value : to;
        special_lo = std::min(ax[k].lo, special_end_lo);
        special_hi = std::max(ax[k].hi, special_end_hi);
        break;
      }
      case StepKind::sine: {
        motion = st.sine.frequency_hz > 0.0 ? st.sine.settle_cycles / st.sine.frequency_hz : 0.0;
        dwell = st.sine.frequency_hz > 0.0 ? st.sine.cycles / st.sine.frequency_hz : 0.0;
        // Whether the controller starts the sine at the current position or centres it there,
        // the axis stays within A (1 + |sin phase|) of it.
        const double reach =
            st.sine.amplitude_deg * (1.0 + std::abs(std::sin(st.sine.phase_deg * kPi / 180.0)));
        special_axis = true;
        special_lo = ax[k].lo - reach;
        special_hi = ax[k].hi + reach;
        special_end_lo = ax[k].lo;
        special_end_hi = ax[k].hi;
        break;
      }
      case StepKind::dwell:
        break;
      case StepKind::wait:
        dwell = 0.0;
        switch (st.wait.until) {
          case WaitUntil::time:
            dwell = st.wait.duration.count();
            break;
          case WaitUntil::at_rate: {
            const double need = ax[k].ramp_time() + table_settle;
            dwell = need;
            max_extra = std::max(0.0, st.wait.timeout.count() - need);
            break;
          }
          case WaitUntil::temperature:
            dwell = st.wait.hold.count();
            max_extra = std::max(0.0, st.wait.timeout.count() - dwell);
            break;
        }
        break;
    }
    const double duration = motion + settle + dwell;
    for (int i = 0; i < kAxes; ++i) {
      auto& a = ax[static_cast<std::size_t>(i)];
      if (special_axis && static_cast<std::size_t>(i) == k) {
        a.include(special_lo, special_hi);
        a.lo = special_end_lo;
        a.hi = special_end_hi;
        continue;
      }
      a.advance(duration);
      a.widen(max_extra);
    }
    t.motion = Seconds{motion};
    t.settle = Seconds{settle};
    t.dwell = Seconds{dwell};
    t.duration = Seconds{duration};
    t.max_duration = Seconds{duration + max_extra};
    for (int i = 0; i < kAxes; ++i)
      t.positions[static_cast<std::size_t>(i)] = ax[static_cast<std::size_t>(i)].seen;
    now += duration;
    now_max += duration + max_extra;
    tl.steps.push_back(t);
  }
  // The runner stops the table after the last step.
  double stop = 0.0;
  for (auto& a : ax) {
    a.seen = {a.lo, a.hi};
    a.command(0.0, 0.0);
    stop = std::max(stop, a.ramp_time());
  }
  for (auto& a : ax) a.advance(stop);
  tl.final_stop = Seconds{stop};
  tl.total = Seconds{now + stop};
  tl.max_total = Seconds{now_max + stop};
  for (int i = 0; i < kAxes; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    PositionRange r = ax[ui].seen;
    for (const auto& s : tl.steps) {
      r.min_deg = std::min(r.min_deg, s.positions[ui].min_deg);
      r.max_deg = std::max(r.max_deg, s.positions[ui].max_deg);
    }
    tl.positions[ui] = r;
  }
  return tl;
}

std::string describe(const Step& s) {
  std::string out;
  const std::string axis = "axis " + std::to_string(s.axis);
  switch (s.kind) {
    case StepKind::rate:
      out = "rate " + axis + " -> " + signed_num(s.rate.value) + " deg/s at " + num(s.accel.value) +
            " deg/s^2, " + settle_text(s.settle) + ", dwell " + seconds_text(s.dwell);
      break;
    case StepKind::position:
      out = (s.relative ? "move " + axis + " by " + signed_num(s.position.value)
                        : "position " + axis + " -> " + num(s.position.value)) +
            " deg (slew " + num(std::abs(s.rate.value)) + " deg/s, " + num(s.accel.value) +
            " deg/s^2), " + settle_text(s.settle) + ", dwell " + seconds_text(s.dwell);
      break;
    case StepKind::sine: {
      const double w = 2.0 * kPi * s.sine.frequency_hz;
      out = "sine " + axis + ": " + num(s.sine.amplitude_deg) + " deg at " +
            num(s.sine.frequency_hz) + " Hz, phase " + num(s.sine.phase_deg) + " deg, " +
            (s.sine.settle_cycles > 0 ? std::to_string(s.sine.settle_cycles) + " settle + " : "") +
            std::to_string(s.sine.cycles) + " recorded cycles (peak " +
            num(std::round(w * s.sine.amplitude_deg * 1000.0) / 1000.0) + " deg/s)";
      break;
    }
    case StepKind::rest:
      out = "rest: every axis -> 0 deg/s at " + num(s.accel.value) + " deg/s^2, " +
            settle_text(s.settle) + ", dwell " + seconds_text(s.dwell);
      break;
    case StepKind::dwell:
      out = "dwell " + seconds_text(s.dwell) + " (input axis at " +
            signed_num(s.input_axis_rate.value) + " deg/s)";
      break;
    case StepKind::wait:
      switch (s.wait.until) {
        case WaitUntil::time:
          out = "wait " + seconds_text(s.wait.duration);
          break;
        case WaitUntil::at_rate:
          out = "wait for AT_RATE on " + axis + " (timeout " + seconds_text(s.wait.timeout) + ")";
          break;
        case WaitUntil::temperature:
          out = "wait for temperature " + num(s.wait.temperature_c) + " +/- " +
                num(s.wait.tolerance_c) + " degC held " + seconds_text(s.wait.hold) + " (timeout " +
                format_duration(s.wait.timeout) + ")";
          break;
      }
      if (s.wait.until != WaitUntil::time)
        out += s.wait.continue_on_timeout ? ", continue on timeout" : ", abort on timeout";
      break;
  }
  if (!s.label.empty()) out += " [" + s.label + "]";
  return out;
}

std::string format_number(double v) {
  char buf[32];
  // Shortest text that reads back as v, after rounding away float noise (1e-9).
  const double r = std::round(v * 1e9) / 1e9;
  const auto res = std::to_chars(buf, buf + sizeof buf, r == 0.0 ? 0.0 : r);
  return {buf, res.ptr};
}

std::string format_duration(Seconds s) {
  const double v = s.count();
  char buf[64];
  if (!std::isfinite(v)) return "?";
  if (v < 60.0) {
    std::snprintf(buf, sizeof buf, "%.3g s", v);
    return buf;
  }
  const auto total = static_cast<long long>(std::llround(v));
  const long long h = total / 3600, m = (total % 3600) / 60, sec = total % 60;
  if (h > 0)
    std::snprintf(buf, sizeof buf, "%lld h %02lld min %02lld s", h, m, sec);
  else
    std::snprintf(buf, sizeof buf, "%lld min %02lld s", m, sec);
  return buf;
}

}  // namespace fogrig::rig::plan
