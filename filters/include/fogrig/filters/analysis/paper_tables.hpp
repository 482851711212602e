#pragma once
/// The seed paper's published results, transcribed for `fogrig replicate` to print beside the
/// reproduced values (docs/algorithms.md §11.1-11.3). Source: the seed paper (Sensors 15(10),
/// 26940, 2015; shared/seed/000_0d7d13f6df214a60.txt), Tables 1, 2 and 3, digits as printed.
/// Data only: constexpr, no state.
#include <array>
#include <optional>
#include <string_view>

namespace fogrig::filters::analysis::paper {

/// Filter columns of the tables, in the paper's order.
inline constexpr std::array<std::string_view, 4> kFilters = {"CKF", "RWE-AKFG", "AMA-RWE-DMAKF",
                                                             "AMA-RWE-DFAKF"};

/// Table 1: Allan analysis of the static signal. Q, K and R are "-" for every row.
struct Table1Row {
  std::string_view method;  ///< "Input" or one of kFilters
  double n_deg_rt_h;        ///< angle random walk N [deg/sqrt(h)] as printed
  double b_deg_h;           ///< bias instability B [deg/h] as printed
};
inline constexpr std::array<Table1Row, 5> kTable1 = {{
    {"Input", 2.829e-3, 4.065e-4},
    {"CKF", 1.446e-4, 4.969e-6},
    {"RWE-AKFG", 6.702e-5, 2.398e-6},
    {"AMA-RWE-DMAKF", 6.711e-5, 2.282e-6},
    {"AMA-RWE-DFAKF", 6.705e-5, 2.264e-6},
}};
/// Table 1 setting: 3 h static record at 100 Hz (docs/algorithms.md §9).
inline constexpr double kTable1SampleRateHz = 100.0;

/// One row of Tables 2 and 3: the commanded rate of a constant-rate segment and the RMSE
/// (paper eq. 47) of the input and of each filter over that segment [deg/s].
struct RmseRow {
  double rate_dps;
  double input;
  std::array<double, 4> filter;  ///< in kFilters order
};

/// Table 2: +-50 deg/s profile at 100 Hz (16 segments).
inline constexpr double kTable2SampleRateHz = 100.0;
inline constexpr std::array<RmseRow, 16> kTable2 = {{
    {50, 0.0384, {0.0055, 0.0040, 0.0040, 0.0040}},
    {20, 0.0462, {0.0071, 4.6724, 0.0056, 0.0038}},
    {10, 0.0573, {0.0067, 0.7951, 0.0055, 0.0036}},
    {8, 0.1145, {0.0064, 0.0103, 0.0064, 0.0032}},
    {6, 0.0515, {0.0069, 0.0071, 0.0056, 0.0037}},
    {4, 0.0403, {0.0071, 0.0095, 0.0054, 0.0038}},
    {2, 0.0358, {0.0070, 0.0097, 0.0052, 0.0037}},
    {0, 0.0351, {0.0073, 0.0087, 0.0054, 0.0040}},
    {0, 0.0349, {0.0072, 0.0039, 0.0053, 0.0039}},
    {-2, 0.0366, {0.0073, 0.0102, 0.0055, 0.0040}},
    {-4, 0.0441, {0.0071, 0.0102, 0.0055, 0.0046}},
    {-6, 0.0657, {0.0069, 0.0102, 0.0058, 0.0037}},
    {-8, 0.1552, {0.0069, 0.0117, 0.0075, 0.0040}},
    {-10, 0.0778, {0.0068, 0.0071, 0.0060, 0.0037}},
    {-20, 0.0402, {0.0072, 0.7679, 0.0055, 0.0039}},
    {-50, 0.0369, {0.0072, 4.6649, 0.0054, 0.0039}},
}};

/// Table 3: +-200 deg/s alternating profile at 200 Hz (26 segments).
inline constexpr double kTable3SampleRateHz = 200.0;
inline constexpr std::array<RmseRow, 26> kTable3 = {{
    {0, 0.0566, {0.0087, 0.0056, 0.0056, 0.0055}},
    {-2, 0.0633, {0.0165, 0.0138, 0.0082, 0.0063}},
    {2, 0.0637, {0.0163, 0.0137, 0.0081, 0.0062}},
    {-4, 0.1208, {0.0233, 0.0221, 0.0087, 0.0067}},
    {4, 0.1215, {0.0234, 0.0237, 0.0150, 0.0075}},
    {-6, 0.1375, {0.0205, 0.0809, 0.0186, 0.0075}},
    {6, 0.1393, {0.0208, 0.1616, 0.0187, 0.0083}},
    {-8, 0.1619, {0.0210, 0.2794, 0.0176, 0.0081}},
    {8, 0.1635, {0.0204, 0.4068, 0.0170, 0.0072}},
    {-10, 0.1694, {0.0215, 0.5742, 0.0175, 0.0079}},
    {10, 0.1681, {0.0197, 0.7436, 0.0163, 0.0074}},
    {-20, 0.1317, {0.0239, 1.8871, 0.0213, 0.0085}},
    {20, 0.1300, {0.0226, 3.3568, 0.0201, 0.0081}},
    {-50, 0.1327, {0.0174, 8.8623, 0.0156, 0.0067}},
    {50, 0.1214, {0.0161, 15.5376, 0.0153, 0.0066}},
    {-80, 0.1138, {0.0118, 23.1207, 0.0107, 0.0059}},
    {80, 0.1082, {0.0117, 31.3297, 0.0109, 0.0059}},
    {-100, 0.1000, {0.0114, 37.0857, 0.0098, 0.0054}},
    {100, 0.0958, {0.0111, 43.3255, 0.0096, 0.0051}},
    {-150, 0.0972, {0.0100, 59.1451, 0.0096, 0.0053}},
    {150, 0.0968, {0.0102, 76.2005, 0.0097, 0.0052}},
    {-180, 0.1041, {0.0098, 86.9188, 0.0086, 0.0052}},
    {180, 0.1049, {0.0099, 97.8416, 0.0087, 0.0054}},
    {-200, 0.1107, {0.0096, 105.2709, 0.0085, 0.0049}},
    {200, 0.1106, {0.0109, 112.7862, 0.0088, 0.0053}},
    {0, 0.0563, {0.0103, 43.2174, 0.0087, 0.0055}},
}};

/// Paper, Fig. 13: convergence after the -50 -> +50 deg/s step at 200 Hz [s], kFilters order.
inline constexpr std::array<double, 4> kConvergenceS = {1.2, 30.0, 0.4, 0.2};

}  // namespace fogrig::filters::analysis::paper
