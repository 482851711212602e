#pragma once
/// Synthetic gyro signals with known statistics, for tests, benchmarks and `fogrig replicate`:
/// IEEE Std 952 noise terms (with their exact Allan variance) and the rate-step profiles of the
/// seed paper's dynamic tests (docs/algorithms.md §11.5), ramped with a table acceleration limit.
///
/// Deterministic: every generator takes its seed (std::mt19937_64), no global state, any
/// thread. Units: deg/s, s, Hz.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "fogrig/filters/filter.hpp"

namespace fogrig::filters::analysis {

/// IEEE Std 952 noise terms of a simulated gyro, in the report units (noise_terms.hpp).
///
/// How each term is made, per sample at fs (tau0 = 1/fs), in deg/s:
/// - Q: white angle noise of std Q (converted to deg), differenced into rate: AVAR = 3 Q^2/tau^2
///   exactly.
/// - N: white rate noise of std N sqrt(fs): AVAR = N^2/tau exactly.
/// - B: a sum of first-order Gauss-Markov (AR(1)) processes with correlation times spaced
///   `flicker_per_decade` per decade from `flicker_tau_min_s` to `flicker_tau_max_s`, each of
///   variance ln(r) B^2 / pi (r = the spacing ratio), so that their summed spectrum approximates
///   the flicker spectrum B^2 / (2 pi f) (two-sided) between the band edges. The Allan
///   deviation of this part is flat at 0.664 B only for tau well inside the band; its exact
///   AVAR is given by gyro_noise_avar() (so a test knows what the generated B truly is).
/// - K: a random walk of the rate with steps of std K sqrt(tau0): AVAR = K^2 tau/3 +
///   K^2 tau0^2/(6 tau) exactly.
/// - R: a deterministic ramp R t: AVAR = R^2 tau^2/2.
struct GyroNoiseModel {
  double q_urad = 0.0;
  double n_deg_rt_h = 0.0;
  double b_deg_h = 0.0;
  double k_deg_h15 = 0.0;
  double r_deg_h2 = 0.0;
  double flicker_tau_min_s = 1.0;    ///< shortest Gauss-Markov correlation time [s]
  double flicker_tau_max_s = 1.0e4;  ///< longest [s]
  int flicker_per_decade = 2;        ///< processes per decade of correlation time
};

/// n rate samples [deg/s] of the model at fs_hz, zero mean apart from the noise itself.
[[nodiscard]] std::vector<double> generate_gyro_noise(const GyroNoiseModel& model, std::size_t n,
                                                      double fs_hz, std::uint64_t seed);

/// Exact Allan variance [(deg/s)^2] of generate_gyro_noise()'s output at cluster size m
/// (tau = m/fs): the sum of the terms' exact discrete-time AVARs.
[[nodiscard]] double gyro_noise_avar(const GyroNoiseModel& model, std::size_t m, double fs_hz);

/// One constant-rate step of a turntable profile.
struct ProfileStep {
  double rate_dps = 0.0;    ///< commanded rate
  double duration_s = 0.0;  ///< dwell, from the command (the ramp is part of it)
};

/// A sampled profile: the commanded rate per sample (true rate, ramped) and the segments.
struct RateProfile {
  double fs_hz = 0.0;
  std::vector<double> truth_dps;      ///< the table rate: commanded, ramped at the accel limit
  std::vector<double> commanded_dps;  ///< the step command (no ramp)
  std::vector<std::size_t> onsets;    ///< first sample of each step (a command change)
};

/// Samples the steps at fs_hz, each rate change ramped at accel_dps2 (> 0; a ramp longer than
/// its step is cut by the next command).
[[nodiscard]] RateProfile ramped_profile(std::span<const ProfileStep> steps, double fs_hz,
                                         double accel_dps2);

/// The seed paper's dynamic profiles (docs/algorithms.md §11.2, §11.3): Table 2's 16 rates
/// (50, 20, ... -50) and Table 3's 26 rates (0, -2, 2, ... -200, 200, 0), each held
/// `segment_s`, the first `first_segment_s` (>= 61 s so the AR fit sees 6000 clean differences).
[[nodiscard]] std::vector<ProfileStep> paper_table2_steps(double segment_s = 20.0,
                                                          double first_segment_s = 61.0);
[[nodiscard]] std::vector<ProfileStep> paper_table3_steps(double segment_s = 20.0,
                                                          double first_segment_s = 61.0);

/// §11.5 data of the paper's character: truth + white noise of std `white_sigma_dps` + a
/// first-order Gauss-Markov drift of std `drift_sigma_dps` and correlation time
/// `drift_tau_s`. Returns the measured rate per sample.
struct PaperNoise {
  double white_sigma_dps = 0.038;
  double drift_sigma_dps = 0.0006;  ///< about 1.5 % of the white sigma
  double drift_tau_s = 100.0;
};
[[nodiscard]] std::vector<double> paper_measurement(std::span<const double> truth_dps, double fs_hz,
                                                    const PaperNoise& noise, std::uint64_t seed);

/// The command hints a rig would give for a sampled profile (cskf, docs/algorithms.md §13): one per
/// onset whose command differs from the previous one, at the ramp's start (input position
/// onset - 1: sample `onset` already holds the first ramp increment) plus a timing error drawn
/// uniformly from [-timing_error_s, +timing_error_s] (a generator seeded from `seed`, independent
/// of paper_measurement()'s), with the profile's acceleration.
[[nodiscard]] std::vector<CommandHint> profile_hints(const RateProfile& profile, double accel_dps2,
                                                     double timing_error_s, std::uint64_t seed);

}  // namespace fogrig::filters::analysis
