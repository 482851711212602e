# fogrig::filters: Eigen estimators (the seed paper's filters, AMA detector, AR models) and
# signal analysis (analysis/: Allan deviation, calibration, segment metrics).
# Numbers in, numbers out: an explicit dt, never a clock, no I/O.
add_library(fogrig_filters
  src/analysis/allan.cpp
  src/analysis/calibration.cpp
  src/analysis/noise_terms.cpp
  src/analysis/segments.cpp
  src/analysis/synthetic.cpp
  src/ar_model.cpp
  src/ama.cpp
  src/chi_square.cpp
  src/params.cpp
  src/filter.cpp)
add_library(fogrig::filters ALIAS fogrig_filters)
target_include_directories(fogrig_filters PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fogrig_filters PUBLIC Eigen3::Eigen PRIVATE fogrig::warnings)
# Boost.Math (header-only): chi-squared quantiles for the Allan confidence intervals.
target_link_libraries(fogrig_filters PRIVATE Boost::headers)
# Eigen's fixed-size expression templates are not inlined at -O0: a 3-state Kalman step then costs
# ~40 us under ASan, and the filter tests run whole synthetic records (10^5 samples per filter).
# The library is therefore optimised lightly in Debug too; the sanitizers stay on.
target_compile_options(fogrig_filters PRIVATE $<$<CONFIG:Debug>:-O1>)
# The two least-squares fits (calibration's rate model, the Allan variance's noise terms) each
# instantiate Eigen's dynamic QR, inverse and products: ~60 s of compile each in the dev build.
# Compiled as one unity batch they instantiate them once (74 s for both). Each file still compiles
# on its own; their anonymous namespaces share no names.
set_source_files_properties(src/analysis/calibration.cpp src/analysis/noise_terms.cpp
                            PROPERTIES UNITY_GROUP least_squares)
set_target_properties(fogrig_filters PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
