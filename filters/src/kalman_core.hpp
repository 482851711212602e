#pragma once
// The Kalman filter steps of the five filters on one AR model (docs/algorithms.md §2, §5-8),
// internal to fogrig::filters. Nx = 2 (static AR(2)) or 3 (dynamic ARIMA(2,1,0)). H = [1, 0, ...]
// and Gamma = [1, 0, ...]^T throughout, so H P H^T = P(0,0), P H^T = P.col(0) and Gamma Q Gamma^T
// adds Q to P(0,0); the innovation covariance is a scalar and every inverse a division.
#include <type_traits>
#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "fogrig/filters/ar_model.hpp"
#include "fogrig/filters/chi_square.hpp"
#include "fogrig/filters/filter.hpp"
#include "fogrig/filters/params.hpp"
#include "fogrig/filters/random_weights.hpp"

namespace fogrig::filters::detail {

/// The last W values, newest first and contiguous: slot h and h + W hold the same value, so
/// data()[0..W) runs from the newest to the oldest without a modulo.
template <class T>
class Window {
 public:
  void init(std::size_t w) {
    w_ = w;
    buf_.assign(2 * w, zero());
    h_ = 0;
    size_ = 0;
  }
  void clear() {
    h_ = 0;
    size_ = 0;
  }
  // A zero of T: an Eigen vector's T{} is uninitialised (GCC 12 -O3 -Wmaybe-uninitialized).
  static T zero() {
    if constexpr (std::is_arithmetic_v<T>)
      return T{};
    else
      return T::Zero();
  }
  void push(const T& v) {
    h_ = h_ == 0 ? w_ - 1 : h_ - 1;
    buf_[h_] = v;
    buf_[h_ + w_] = v;
    if (size_ < w_) ++size_;
  }
  [[nodiscard]] bool full() const { return size_ == w_; }
  [[nodiscard]] std::size_t size() const { return size_; }
  /// i = 0: newest.
  [[nodiscard]] const T& operator[](std::size_t i) const { return buf_[h_ + i]; }

 private:
  std::vector<T> buf_;
  std::size_t w_ = 0, h_ = 0, size_ = 0;
};

/// The sum of the last M values pushed since clear() (of all of them while fewer than M). The
/// running sum is recomputed from the values once per M pushes, so rounding does not accumulate.
class RunningSum {
 public:
  void init(std::size_t m) {
    buf_.assign(std::max<std::size_t>(m, 1), 0.0);
    clear();
  }
  void clear() {
    sum_ = 0.0;
    n_ = 0;
    h_ = 0;
  }
  double push(double v) {
    if (n_ == buf_.size())
      sum_ -= buf_[h_];
    else
      ++n_;
    buf_[h_] = v;
    sum_ += v;
    if (++h_ == buf_.size()) {
      h_ = 0;
      sum_ = 0.0;
      for (std::size_t i = 0; i < n_; ++i) sum_ += buf_[i];
    }
    return sum_;
  }

 private:
  std::vector<double> buf_;
  double sum_ = 0.0;
  std::size_t n_ = 0, h_ = 0;
};

struct StepResult {
  double value;
  bool flag;
  UpdateResult result;
};

template <int Nx>
class KalmanCore {
 public:
  using Vec = Eigen::Matrix<double, Nx, 1>;
  using Mat = Eigen::Matrix<double, Nx, Nx>;

  /// r0_dps2: cskf's initial R-hat (§13: var(diff(z) over the fit stretch) / 2); unused by the
  /// other filters.
  KalmanCore(FilterKind kind, const FilterParams& p, const Ar2Model& model, bool chi2_detector,
             double r0_dps2 = 0.0)
      : kind_(kind),
        p_(p),
        chi2_(chi2_detector),
        w_(p.rwe_window_samples),
        weights_(p.seed, p.deterministic_weights, p.weight_sampler) {
    if constexpr (Nx == 2) {
      phi_ = static_transition(model);
      mu_ = model.mean_dps;
    } else {
      phi_ = dynamic_transition(model);
      mu_ = 0.0;
    }
    q_ = p.q_process_dps2;
    r_ = p.r_measurement_dps2;
    q_transition_ = p.dm_q_over_r_transition * r_;
    r_min_ = p.r_min_fraction * r_;
    scale_ =
        p.innovation_weight_scale == InnovationWeightScale::window ? static_cast<double>(w_) : 1.0;
    if (chi2_) {
      chi2_m_ = p.chi2.window_samples;
      chi2_threshold_ = chi_square_quantile_upper(p.chi2.alpha, chi2_m_);
      chi2_hold_ = p.chi2.hold_samples == 0 ? w_ : p.chi2.hold_samples;
    }
    if (kind_ == FilterKind::cskf) {
      const double ratio = 100.0 / p.fs_hz;
      ks_ = p.cskf.ks_100hz * ratio * ratio;
      r0_ = r0_dps2 > 0.0 && std::isfinite(r0_dps2) ? r0_dps2 : r_;
      alarm_short_ = chi_square_quantile_upper(p.cskf.alarm_alpha, p.cskf.alarm_short_samples);
      alarm_long_ = chi_square_quantile_upper(p.cskf.alarm_alpha, p.cskf.alarm_long_samples);
    }
    reset();
  }

  void reset() {
    x_.setZero();
    p_mat_ = Mat::Identity() * p_.p0_dps2;
    v_.init(w_);
    d_.init(w_);
    xh_.init(w_);
    wt_.assign(w_, 0.0);
    wt2_.assign(w_, 0.0);
    weights_.reset();
    rhat_frozen_ = r_;
    frozen_ = false;
    k_frozen_.setZero();
    chi2_terms_.init(std::max<std::size_t>(chi2_m_, 1));
    chi2_left_ = 0;
    chi2_count_ = 0;
    chi2_var_ = 0.0;
    rhat_ = r0_;
    steps_ = 0;
    hold_left_ = 0;
    if (kind_ == FilterKind::cskf) {
      s_short_.init(p_.cskf.alarm_short_samples);
      s_long_.init(p_.cskf.alarm_long_samples);
      eq_wt_.assign(w_, 1.0 / static_cast<double>(w_));
    }
    clear_alarm_windows();
  }

  /// One sample: raw rate z [deg/s] and the detector flag for it (ignored when the chi2 detector
  /// is internal; then the returned flag is its decision). cskf: `flag` says the sample lies in
  /// a hint window; the returned flag says it got the transition update (hinted or alarm).
  StepResult step(double z, bool flag) {
    if (frozen_) [[likely]] {
      // CKF at its fixed point: P_k == P_{k-1} bit for bit, so the covariance recursion would
      // reproduce the same P and K forever; the state update below is the same expression.
      if (!std::isfinite(z)) return gate(z, false);
      const Vec xp = phi_ * x_;
      const double v = (z - mu_) - xp(0);
      x_ = xp + k_frozen_ * v;
      return {x_(0) + mu_, false, UpdateResult::accepted};
    }
    if (!std::isfinite(z)) return gate(z, flag);
    const double y = z - mu_;
    const Vec xp = phi_ * x_;
    const double v = y - xp(0);

    if (chi2_) flag = chi2_decide(v);

    if (kind_ == FilterKind::cskf) {
      flag = step_cskf(xp, v, flag);
      if (!x_.allFinite() || !p_mat_.allFinite()) [[unlikely]] {
        x_ = xp.allFinite() ? xp : Vec::Zero();
        p_mat_ = Mat::Identity() * p_.p0_dps2;
        return {x_(0) + mu_, flag, UpdateResult::numerical_failure};
      }
      return {x_(0) + mu_, flag, UpdateResult::accepted};
    }

    Vec k;
    switch (kind_) {
      case FilterKind::ckf: {
        const Mat p_prev = p_mat_;
        const Mat pp = predict_cov(q_);
        k = update_ckf(xp, pp, v, r_);
        if (p_mat_ == p_prev) {
          frozen_ = true;
          k_frozen_ = k;
        }
        break;
      }
      case FilterKind::dmkf: {
        const Mat pp = predict_cov(flag ? q_transition_ : q_);
        k = update_ckf(xp, pp, v, r_);
        break;
      }
      case FilterKind::rwe_akfg:
        k = update_rwe(xp, predict_cov(q_), v);
        break;
      case FilterKind::dmakf:
        if (flag) {
          const Mat pp = predict_cov(q_transition_);
          v_.push(v);
          k = update_ckf(xp, pp, v, r_);
        } else {
          k = update_rwe(xp, predict_cov(q_), v);
        }
        break;
      case FilterKind::cskf:
        break;  // step_cskf above
      case FilterKind::dfakf:
        if (flag && d_.full()) {
          k = update_dfakf_transition(xp, v);
        } else {
          const Mat pp = predict_cov(q_);
          k = update_rwe(xp, pp, v);
          d_.push(lift(xp, pp, k, v));
          xh_.push(x_);
        }
        break;
    }
    (void)k;
    if (!x_.allFinite() || !p_mat_.allFinite()) [[unlikely]] {
      x_ = xp.allFinite() ? xp : Vec::Zero();
      p_mat_ = Mat::Identity() * p_.p0_dps2;
      return {x_(0) + mu_, flag, UpdateResult::numerical_failure};
    }
    return {x_(0) + mu_, flag, UpdateResult::accepted};
  }

 private:
  // Eq. 23: Phi P Phi^T + Gamma Q Gamma^T.
  Mat predict_cov(double q) const {
    Mat pp = phi_ * p_mat_ * phi_.transpose();
    pp(0, 0) += q;
    return pp;
  }

  // Joseph form (I - K H) P (I - K H)^T + K R K^T, symmetrised; R is the one the gain used.
  void joseph(const Mat& pp, const Vec& k, double r) {
    const Mat b = pp - k * pp.row(0);
    Mat pn = b - b.col(0) * k.transpose() + (r * k) * k.transpose();
    p_mat_ = 0.5 * (pn + pn.transpose());
  }

  // Eqs. 24-26 with R = r.
  Vec update_ckf(const Vec& xp, const Mat& pp, double v, double r) {
    const Vec k = pp.col(0) / (pp(0, 0) + r);
    x_ = xp + k * v;
    joseph(pp, k, r);
    return k;
  }

  // Eqs. 27-32 with the safeguard of §5: R-hat = max(Sigma*_V - H P H^T, R_min), gain
  // P H^T / (H P H^T + R-hat), Joseph with R-hat. CKF gain (R) while the window fills (k < N).
  Vec update_rwe(const Vec& xp, const Mat& pp, double v) {
    const bool including = p_.innovation_window == InnovationWindow::including_current;
    if (including) v_.push(v);
    double r = r_;
    if (v_.full()) {
      const double sigma = scale_ * innovation_rwe(wt_);
      r = std::max(sigma - pp(0, 0), r_min_);
      rhat_frozen_ = r;
    }
    if (!including) v_.push(v);
    return update_ckf(xp, pp, v, r);
  }

  // Eq. 30: sum_i v_i V_i^2 over the window (newest first), formed as sum_i E_i V_i^2 / sum_i E_i
  // with two partial sums.
  double innovation_rwe(std::vector<double>& e) {
    const double total = weights_.draw_unnormalised(e);
    double s0 = 0.0, s1 = 0.0;
    std::size_t i = 0;
    for (; i + 1 < w_; i += 2) {
      s0 += e[i] * (v_[i] * v_[i]);
      s1 += e[i + 1] * (v_[i + 1] * v_[i + 1]);
    }
    if (i < w_) s0 += e[i] * (v_[i] * v_[i]);
    return (s0 + s1) / total;
  }

  // Eq. 43's prediction error (Literal, Eq46Eq31Gain) or its innovation lift (§8.2 change 1).
  Vec lift(const Vec& xp, const Mat& pp, const Vec& k, double v) const {
    if (p_.transition_mode != DfakfTransitionMode::innovation_lifted) return xp - x_;
    (void)k;
    if (p_.lift == LiftKind::plain) {
      Vec e = Vec::Zero();
      e(0) = v;
      return e;
    }
    return pp.col(0) * (v / pp(0, 0));
  }

  // DFAKF at a flagged sample k > N (§8.2): P-tilde from eq. 46 over the past N epochs (one
  // shared draw for both terms), gain with the frozen R-hat (or, Literal, eq. 32's window).
  Vec update_dfakf_transition(const Vec& xp, double v) {
    weights_.draw(wt_);
    const Mat pt = window_cov(wt_, w_, p_.rwe_centring);
    double r = rhat_frozen_;
    if (p_.transition_mode == DfakfTransitionMode::literal) {
      const bool including = p_.innovation_window == InnovationWindow::including_current;
      if (including) v_.push(v);
      r = std::max(scale_ * innovation_rwe(wt2_) - pt(0, 0), r_min_);
      if (!including) v_.push(v);
    } else {
      v_.push(v);
    }
    const Vec k = update_ckf(xp, pt, v, r);
    d_.push(lift(xp, pt, k, v));
    xh_.push(x_);
    return k;
  }

  // Eq. 46 over the newest n entries of the d_ and xh_ windows with weights wt[0..n) (newest
  // first): sum_i w_i [(d_i - m_d)(d_i - m_d)^T + (x_i - m_x)(x_i - m_x)^T], the means plain
  // (window-mean) or weighted.
  Mat window_cov(const std::vector<double>& wt, std::size_t n, RweCentring centring) const {
    Vec md = Vec::Zero(), mx = Vec::Zero();
    if (centring == RweCentring::window_mean) {
      for (std::size_t i = 0; i < n; ++i) {
        md += d_[i];
        mx += xh_[i];
      }
      md /= static_cast<double>(n);
      mx /= static_cast<double>(n);
    } else {
      for (std::size_t i = 0; i < n; ++i) {
        md += wt[i] * d_[i];
        mx += wt[i] * xh_[i];
      }
    }
    Mat pt = Mat::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const Vec a = d_[i] - md;
      const Vec b = xh_[i] - mx;
      pt.noalias() += wt[i] * (a * a.transpose() + b * b.transpose());
    }
    return pt;
  }

  // cskf (docs/algorithms.md §13, docs/replication.md "cskf"): one sample, `hinted` = inside a hint
  // window. Returns whether the sample got the transition update for a reason other than the
  // start-up (hint, alarm or its hold). Choices where §13 is silent:
  //  * The d and x windows hold the past N samples' [V, 0, 0] and filtered states (i = 1..N, the
  //    current sample not included); while fewer than N are in (the start), P~ averages over the
  //    n there are, and with n < 2 (no spread yet) the steady prediction from P_0 stands in, so
  //    that x_0 = 0, P_0 = I lock onto the first sample with K ~ 1.
  //  * The gain and the Joseph update use the R-hat before this sample's R-hat update.
  //  * The fallback's sums run over the steady samples since the last transition sample: while
  //    fewer than M are in, the partial sum is tested against the M-sample threshold (a partial
  //    sum of chi-square terms exceeds it with probability < alpha, so this only makes it
  //    react sooner after a transition, never alarm more often).
  //  * The alarm sample itself gets the transition update, then alarm_hold_samples more.
  bool step_cskf(const Vec& xp, double v, bool hinted) {
    const auto& c = p_.cskf;
    bool transition = hinted || hold_left_ > 0 || steps_ < c.startup_samples;
    const bool held = hold_left_ > 0;
    if (held) --hold_left_;
    bool alarm = false;
    Mat pp;
    if (!transition) {
      pp = predict_cov(ks_ * rhat_);
      if (c.fallback) {
        const double s = v * v / (pp(0, 0) + rhat_);
        const double a = s_short_.push(s);
        const double b = s_long_.push(s);
        alarm = a > alarm_short_ || b > alarm_long_;
      }
      if (alarm) {
        transition = true;
        hold_left_ = c.alarm_hold_samples;
      }
    }
    if (transition) {
      clear_alarm_windows();
      const std::size_t n = d_.size();
      Mat pt;
      if (n >= 2) {
        if (n != eq_n_) {
          std::fill(eq_wt_.begin(), eq_wt_.begin() + static_cast<std::ptrdiff_t>(n),
                    1.0 / static_cast<double>(n));
          eq_n_ = n;
        }
        pt = window_cov(eq_wt_, n, RweCentring::window_mean);
      } else {
        pt = predict_cov(ks_ * rhat_);
      }
      if (hinted) pt(0, 0) += c.hint_inflation * rhat_;
      update_ckf(xp, pt, v, rhat_);
    } else {
      update_ckf(xp, pp, v, rhat_);
      // R-hat on steady, non-alarm samples: the innovation's excess over P-_11, clipped to
      // 9 (P-_11 + R-hat) above and 0.05 R-hat below, averaged over ~r_adapt_samples.
      const double target =
          std::max(std::min(v * v, 9.0 * (pp(0, 0) + rhat_)) - pp(0, 0), 0.05 * rhat_);
      rhat_ += (target - rhat_) / static_cast<double>(c.r_adapt_samples);
    }
    Vec e = Vec::Zero();
    e(0) = v;
    d_.push(e);
    xh_.push(x_);
    ++steps_;
    return hinted || held || alarm;
  }

  void clear_alarm_windows() {
    s_short_.clear();
    s_long_.clear();
  }

  // §8.4 b: V^2 / (H P H^T + R-hat), summed over the last M samples, against chi2_M(1 - alpha),
  // held for chi2_hold_ samples. E[V^2] = H P H^T + R-hat is estimated directly from the
  // innovations: the median of V^2 over samples 32..63 divided by the chi2_1 median 0.4549 (robust
  // to the start-up transient; no decision before sample 64), then an exponential mean over 1024
  // samples of V^2 at the samples that do not exceed the threshold. The RWE gain's own R-hat (a
  // Dirichlet-weighted window of N = 25) is too noisy as a normaliser: with it 17-20 % of the
  // samples of the benchmark's step record were flagged, against alpha = 1e-3; and the nominal R
  // flags every sample when the noise exceeds it (sigma^2 > R).
  bool chi2_decide(double v) {
    const double v2 = v * v;
    if (chi2_count_ < 64) {
      if (chi2_count_ >= 32) chi2_start_[chi2_count_ - 32] = v2;
      if (++chi2_count_ == 64) {
        std::nth_element(chi2_start_.begin(), chi2_start_.begin() + 16, chi2_start_.end());
        chi2_var_ = std::max(chi2_start_[16] / 0.4549364231195724, 1e-300);
      }
      return false;
    }
    chi2_terms_.push(v2 / chi2_var_);
    bool exceed = false;
    if (chi2_terms_.full()) {
      double sum = 0.0;
      for (std::size_t i = 0; i < chi2_m_; ++i) sum += chi2_terms_[i];
      exceed = sum > chi2_threshold_;
    }
    if (exceed) {
      chi2_left_ = chi2_hold_;
      return true;
    }
    chi2_var_ += (v2 - chi2_var_) / 1024.0;
    if (chi2_left_ > 0) {
      --chi2_left_;
      return true;
    }
    return false;
  }

  // Missing sample: prediction only (eq. 22-23), the windows are not touched.
  StepResult gate(double, bool flag) {
    const bool transition = kind_ == FilterKind::dmkf && flag;
    x_ = phi_ * x_;
    if (kind_ == FilterKind::cskf)
      p_mat_ = predict_cov(ks_ * rhat_);
    else if (!frozen_)
      p_mat_ = predict_cov(transition ? q_transition_ : q_);
    return {x_(0) + mu_, flag, UpdateResult::gated_out};
  }

  FilterKind kind_;
  FilterParams p_;
  bool chi2_;
  std::size_t w_;
  Mat phi_;
  double mu_ = 0.0;
  double q_ = 0.0, r_ = 0.0, q_transition_ = 0.0, r_min_ = 0.0, scale_ = 1.0;
  Vec x_;
  Mat p_mat_;
  Window<double> v_;
  Window<Vec> d_;
  Window<Vec> xh_;
  std::vector<double> wt_, wt2_;
  DirichletWeights weights_;
  double rhat_frozen_ = 0.0;
  bool frozen_ = false;
  Vec k_frozen_;
  // chi2
  std::size_t chi2_m_ = 1;
  double chi2_threshold_ = 0.0;
  std::size_t chi2_hold_ = 0;
  Window<double> chi2_terms_;
  std::size_t chi2_left_ = 0;
  std::size_t chi2_count_ = 0;
  double chi2_var_ = 0.0;
  std::array<double, 32> chi2_start_{};
  // cskf
  double ks_ = 0.0, r0_ = 0.0, rhat_ = 0.0;
  double alarm_short_ = 0.0, alarm_long_ = 0.0;
  std::uint64_t steps_ = 0;
  std::size_t hold_left_ = 0;
  RunningSum s_short_, s_long_;
  std::vector<double> eq_wt_;
  std::size_t eq_n_ = 0;
};

}  // namespace fogrig::filters::detail
