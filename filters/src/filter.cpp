// The filter pipeline (AR fit buffer -> detector -> Kalman step) and the registry.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <variant>

#include "fogrig/filters/ama.hpp"
#include "fogrig/filters/filter.hpp"
#include "fogrig/filters/registry.hpp"
#include "kalman_core.hpp"

namespace fogrig::filters {

std::vector<FilterOutput> Filter::run(std::span<const double> z_dps, Seconds dt) {
  reset();
  std::vector<FilterOutput> all;
  all.reserve(z_dps.size());
  for (double z : z_dps) {
    const auto o = push(z, dt);
    all.insert(all.end(), o.begin(), o.end());
  }
  const auto o = finish();
  all.insert(all.end(), o.begin(), o.end());
  return all;
}

std::vector<FilterOutput> Filter::run(std::span<const double> z_dps, Seconds dt,
                                      std::span<const CommandHint> hints,
                                      std::span<const double> at_rate_samples) {
  reset();
  for (const auto& h : hints) hint(h);
  for (const double s : at_rate_samples) at_rate(s);
  std::vector<FilterOutput> all;
  all.reserve(z_dps.size());
  for (double z : z_dps) {
    const auto o = push(z, dt);
    all.insert(all.end(), o.begin(), o.end());
  }
  const auto o = finish();
  all.insert(all.end(), o.begin(), o.end());
  return all;
}

namespace {

constexpr std::string_view kNames[] = {"ckf", "rwe-akfg", "dmkf", "dmakf", "dfakf", "cskf"};
// cskf is not the paper's: its "paper name" is the name docs/replication.md gives it.
constexpr std::string_view kPaperNames[] = {"CKF",           "RWE-AKFG",      "AMA-DMKF",
                                            "AMA-RWE-DMAKF", "AMA-RWE-DFAKF", "CSKF"};

constexpr std::string_view kDescriptions[] = {
    "Conventional Kalman filter (Yang et al. 2015, eqs. 22-26) on the fitted AR model with the "
    "paper's fixed Q = 1e-4 and R = 0.01: a time-invariant gain, the same smoothing everywhere; "
    "it lags about a second after a rate step.",
    "RWE-AKFG: the gain from a random-weighting estimate of the innovation covariance (eqs. "
    "27-32). It adapts R to the data, which at low noise raises the gain; after a step it lags "
    "for seconds to minutes (docs/algorithms.md §5).",
    "AMA-DMKF: the CKF with Q switched up at the samples the AMA discontinuity detector flags, so "
    "that it follows steps sooner (§7).",
    "AMA-RWE-DMAKF: the RWE gain in stable regions, the CKF gain with a raised Q at flagged "
    "transitions (§7).",
    "AMA-RWE-DFAKF: the RWE gain everywhere and, at flagged transitions, an RWE estimate of the "
    "predicted covariance (§8): it tracks steps fast, but its steady error is about twice the "
    "CKF's at the paper's noise level.",
    "CSKF, the command-scheduled Kalman filter (not in the paper; docs/replication.md): the rig "
    "tells it when it commands a rate change, so it follows the step at once (gain >= 0.95 in a "
    "window around the ramp) and between commands averages over ~6 s, with a noise estimate "
    "adapted to the data and a chi-square detector for what was not commanded. It assumes the "
    "commanded rate is piecewise constant between hints: no sines, no position moves. On a real "
    "gyro its floor is the bias instability at ~6 s of averaging, not the white noise."};

/// The filters with an AMA stage (offline or fixed-lag) or the internal chi2 detector.
bool kind_has_detector(FilterKind k) {
  return k == FilterKind::dmkf || k == FilterKind::dmakf || k == FilterKind::dfakf;
}

/// A raw sample on its way to the Kalman step.
struct Pending {
  std::uint64_t index;
  double z;
  bool flag;
};

/// Offline frames (§3): the frame's flags are computed when the frame (plus the margin) is in.
class FrameStage {
 public:
  FrameStage(std::size_t q, const AmaParams& p)
      : q_(q), p_(p), margin_(p.frame_margin ? ama_margin_samples(q) : 0) {}
  void reset() {
    z_.clear();
    x_.clear();
    base_ = 0;
    next_frame_ = 0;
    last_finite_ = 0.0;
  }
  void push(std::uint64_t, double z, std::vector<Pending>& out) {
    if (std::isfinite(z)) last_finite_ = z;
    z_.push_back(z);
    x_.push_back(last_finite_);
    const std::uint64_t have = base_ + z_.size();
    if (have >= next_frame_ + p_.frame_samples + margin_) run_frame(have, out);
  }
  void finish(std::vector<Pending>& out) {
    const std::uint64_t have = base_ + z_.size();
    while (next_frame_ < have) run_frame(have, out);
  }
  [[nodiscard]] std::size_t latency() const { return p_.frame_samples - 1 + margin_; }

 private:
  void run_frame(std::uint64_t have, std::vector<Pending>& out) {
    const std::uint64_t a = next_frame_;
    const std::uint64_t b = std::min<std::uint64_t>(have, a + p_.frame_samples);
    const std::uint64_t lo = std::max<std::uint64_t>(base_, a >= margin_ ? a - margin_ : 0);
    const std::uint64_t hi = std::min<std::uint64_t>(have, b + margin_);
    const std::span<const double> seg(x_.data() + (lo - base_), hi - lo);
    const auto r = ama_frame(seg, q_, p_, a - lo, b - lo);
    for (std::uint64_t i = a; i < b; ++i) out.push_back({i, z_[i - base_], r.flags[i - a] != 0});
    next_frame_ = b;
    // Keep the margin before the next frame.
    const std::uint64_t keep_from = next_frame_ >= margin_ ? next_frame_ - margin_ : 0;
    if (keep_from > base_) {
      const auto drop = static_cast<std::ptrdiff_t>(keep_from - base_);
      z_.erase(z_.begin(), z_.begin() + drop);
      x_.erase(x_.begin(), x_.begin() + drop);
      base_ = keep_from;
    }
  }

  std::size_t q_;
  AmaParams p_;
  std::size_t margin_;
  std::vector<double> z_, x_;  // raw (NaN kept) and detector input (last finite value held)
  std::uint64_t base_ = 0, next_frame_ = 0;
  double last_finite_ = 0.0;
};

/// Fixed-lag AMA (§8.4 a) with the delay line of the raw samples.
class LagStage {
 public:
  LagStage(std::size_t q, const AmaParams& p) : ama_(q, p) {
    std::size_t cap = 1;
    while (cap < ama_.latency_samples() + 2) cap <<= 1;
    z_.assign(cap, 0.0);
    mask_ = cap - 1;
    flags_.reserve(cap);
  }
  void reset() {
    ama_.reset();
    last_finite_ = 0.0;
  }
  void push(std::uint64_t index, double z, std::vector<Pending>& out) {
    if (std::isfinite(z)) last_finite_ = z;
    z_[index & mask_] = z;
    flags_.clear();
    ama_.push(last_finite_, flags_);
    for (const auto& f : flags_) out.push_back({f.index, z_[f.index & mask_], f.flag});
  }
  void finish(std::vector<Pending>& out) {
    flags_.clear();
    ama_.finish(flags_);
    for (const auto& f : flags_) out.push_back({f.index, z_[f.index & mask_], f.flag});
  }
  [[nodiscard]] std::size_t latency() const { return ama_.latency_samples(); }

 private:
  FixedLagAma ama_;
  std::vector<double> z_;
  std::size_t mask_ = 0;
  std::vector<FixedLagAma::Flag> flags_;
  double last_finite_ = 0.0;
};

template <int Nx>
class FilterImpl final : public Filter {
 public:
  FilterImpl(FilterKind kind, const FilterParams& p) : kind_(kind), p_(p) {
    const bool det = kind_has_detector(kind);
    const std::size_t q = resolved_ama_q(p);
    if (det && p.mode == Mode::offline)
      stage_.template emplace<FrameStage>(q, p.ama);
    else if (det && p.live_detector == LiveDetector::ama_fixed_lag)
      stage_.template emplace<LagStage>(q, p.ama);
    chi2_ = det && p.mode == Mode::live && p.live_detector == LiveDetector::chi2;
    supplied_ = p.ar_a1.has_value() && p.ar_a2.has_value();
    fit_needed_ = supplied_ ? 0 : p.ar_fit_samples + (p.model == ModelKind::dynamic_arima ? 1 : 0);
    out_.reserve(64);
    pending_.reserve(64);
    reset();
  }

  std::span<const FilterOutput> push(double z, Seconds dt) override {
    out_.clear();
    if (finished_) return {};
    const double ratio = dt.count() * p_.fs_hz;
    if (!(ratio > 0.75 && ratio < 1.25)) ++stats_.irregular_dt;
    const std::uint64_t index = stats_.pushed++;
    if (!core_) [[unlikely]] {
      fit_buf_.push_back(z);
      if (fit_buf_.size() >= fit_needed_) start_filtering();
      return out_;
    }
    feed(index, z);
    return out_;
  }

  std::span<const FilterOutput> finish() override {
    out_.clear();
    if (finished_) return {};
    finished_ = true;
    if (!core_) start_filtering();
    pending_.clear();
    std::visit(
        [this](auto& s) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(s)>, std::monostate>)
            s.finish(pending_);
        },
        stage_);
    for (const auto& pd : pending_) kf_step(pd.index, pd.z, pd.flag);
    return out_;
  }

  void reset() override {
    stats_ = {};
    finished_ = false;
    windows_.clear();
    fit_buf_.clear();
    core_.reset();
    model_.reset();
    std::visit(
        [](auto& s) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(s)>, std::monostate>) s.reset();
        },
        stage_);
    if (supplied_) {
      Ar2Model m;
      m.a1 = *p_.ar_a1;
      m.a2 = *p_.ar_a2;
      m.mean_dps = p_.ar_mean_dps.value_or(0.0);
      m.supplied = true;
      m.method = p_.ar_method;
      make_core(m);
    } else {
      fit_buf_.reserve(fit_needed_);
    }
  }

  FilterKind kind() const noexcept override { return kind_; }
  std::string_view name() const noexcept override { return filter_name(kind_); }
  const FilterParams& params() const noexcept override { return p_; }
  std::size_t latency_samples() const noexcept override {
    return std::visit(
        [](const auto& s) -> std::size_t {
          if constexpr (std::is_same_v<std::decay_t<decltype(s)>, std::monostate>)
            return 0;
          else
            return s.latency();
        },
        stage_);
  }
  std::size_t startup_samples() const noexcept override { return fit_needed_; }
  bool has_detector() const noexcept override {
    return kind_has_detector(kind_) || (kind_ == FilterKind::cskf && p_.cskf.fallback);
  }
  bool accepts_hints() const noexcept override { return kind_ == FilterKind::cskf; }

  void hint(const CommandHint& h) override {
    if (kind_ != FilterKind::cskf || finished_) return;
    if (!(std::abs(h.delta_dps) > 0.0) || !std::isfinite(h.delta_dps) ||
        !std::isfinite(h.sample))
      return;
    const double a = h.accel_dps2 > 0.0 && std::isfinite(h.accel_dps2) ? h.accel_dps2
                                                                       : p_.cskf.accel_dps2;
    const double spread = std::isfinite(h.spread_samples) ? std::max(0.0, h.spread_samples) : 0.0;
    const double fs = p_.fs_hz;
    const double d = p_.cskf.timing_s * fs;
    windows_.push_back({h.sample - d, h.sample + spread + (std::abs(h.delta_dps) / a) * fs + d +
                                          p_.cskf.margin_s * fs});
  }

  void at_rate(double sample) override {
    if (kind_ != FilterKind::cskf || !std::isfinite(sample)) return;
    const double cap = sample + p_.cskf.timing_s * p_.fs_hz;
    for (auto& w : windows_)
      if (w.begin <= sample) w.end = std::min(w.end, cap);
  }
  std::optional<Ar2Model> model() const override { return model_; }
  FilterStats stats() const noexcept override { return stats_; }

 private:
  void make_core(const Ar2Model& m, double r0_dps2 = 0.0) {
    model_ = m;
    core_.emplace(kind_, p_, m, chi2_, r0_dps2);
  }

  void start_filtering() {
    const std::span<const double> seg(fit_buf_.data(), std::min(fit_buf_.size(), fit_needed_));
    // cskf's R-hat_0 (§13): half the variance of the differences of the fit stretch (white
    // noise of variance R gives differences of variance 2R).
    const double r0 = kind_ == FilterKind::cskf ? 0.5 * difference_variance(seg) : 0.0;
    make_core(p_.model == ModelKind::static_ar2 ? fit_static(seg, p_.ar_method)
                                                : fit_dynamic(seg, p_.ar_method),
              r0);
    for (std::size_t i = 0; i < fit_buf_.size(); ++i) feed(i, fit_buf_[i]);
    fit_buf_.clear();
    fit_buf_.shrink_to_fit();
  }

  void feed(std::uint64_t index, double z) {
    if (stage_.index() == 0) {
      kf_step(index, z, false);
      return;
    }
    pending_.clear();
    if (auto* f = std::get_if<FrameStage>(&stage_))
      f->push(index, z, pending_);
    else
      std::get<LagStage>(stage_).push(index, z, pending_);
    for (const auto& pd : pending_) kf_step(pd.index, pd.z, pd.flag);
  }

  void kf_step(std::uint64_t index, double z, bool flag) {
    if (kind_ == FilterKind::cskf) flag = in_window(static_cast<double>(index));
    const auto r = core_->step(z, flag);
    ++stats_.emitted;
    if (r.flag) ++stats_.flagged;
    if (r.result == UpdateResult::gated_out) ++stats_.gated_out;
    if (r.result == UpdateResult::numerical_failure) ++stats_.numerical_failures;
    out_.push_back({index, r.value, r.flag, r.result});
  }

  /// cskf: whether input k lies in a hint window; windows that ended before k are dropped (inputs
  /// come in increasing order).
  bool in_window(double k) {
    bool in = false;
    for (std::size_t i = 0; i < windows_.size();) {
      if (windows_[i].end < k) {
        windows_[i] = windows_.back();
        windows_.pop_back();
        continue;
      }
      in = in || windows_[i].begin <= k;
      ++i;
    }
    return in;
  }

  struct HintWindow {
    double begin, end;  // input positions, inclusive
  };

  FilterKind kind_;
  FilterParams p_;
  std::vector<HintWindow> windows_;
  std::variant<std::monostate, FrameStage, LagStage> stage_;
  bool chi2_ = false;
  bool supplied_ = false;
  std::size_t fit_needed_ = 0;
  bool finished_ = false;
  std::vector<double> fit_buf_;
  std::optional<detail::KalmanCore<Nx>> core_;
  std::optional<Ar2Model> model_;
  std::vector<FilterOutput> out_;
  std::vector<Pending> pending_;
  FilterStats stats_;
};

}  // namespace

std::span<const std::string_view> filter_names() noexcept {
  return kNames;
}

std::string_view filter_name(FilterKind kind) noexcept {
  return kNames[static_cast<std::size_t>(kind)];
}

std::string_view paper_name(FilterKind kind) noexcept {
  return kPaperNames[static_cast<std::size_t>(kind)];
}

std::string_view filter_description(FilterKind kind) noexcept {
  return kDescriptions[static_cast<std::size_t>(kind)];
}

std::optional<FilterKind> parse_filter_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < std::size(kNames); ++i)
    if (kNames[i] == name) return static_cast<FilterKind>(i);
  return std::nullopt;
}

std::string filter_names_list() {
  std::string s;
  for (auto n : kNames) {
    if (!s.empty()) s += ", ";
    s += n;
  }
  return s;
}

std::unique_ptr<Filter> make_filter(std::string_view name, const FilterParams& p) {
  const auto kind = parse_filter_name(name);
  if (!kind)
    throw ParamError("filter", "unknown filter '" + std::string(name) +
                                   "' (valid: " + filter_names_list() + ")");
  validate(p);
  if (*kind == FilterKind::cskf && p.model != ModelKind::dynamic_arima)
    throw ParamError("model", "cskf runs on the dynamic model only (docs/algorithms.md §13)");
  if (p.model == ModelKind::static_ar2) return std::make_unique<FilterImpl<2>>(*kind, p);
  return std::make_unique<FilterImpl<3>>(*kind, p);
}

std::unique_ptr<Filter> make_filter(std::string_view name,
                                    const std::map<std::string, std::string>& kv,
                                    const FilterParams& base) {
  return make_filter(name, params_from_map(kv, base));
}

}  // namespace fogrig::filters
