# The noise-term recovery test simulates 4.2e6 gyro samples (Debug + ASan: ~10 s alone, more on
# a loaded machine), hence the longer per-test timeout.
fogrig_add_tests(fogrig_filters_tests LABEL unit TIMEOUT 180
  SOURCES allan_test.cpp
          noise_terms_test.cpp
          calibration_test.cpp
          segments_test.cpp
          paper_test.cpp
          ar_model_test.cpp
          random_weights_test.cpp
          ama_test.cpp
          ckf_test.cpp
          filter_api_test.cpp
          paper_expectations_test.cpp
          cskf_test.cpp
  LIBS fogrig::filters)
