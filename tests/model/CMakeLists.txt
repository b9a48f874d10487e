polyelastic_test(model SOURCES test_model.cpp test_calibration.cpp test_shipped_calibrations.cpp DEPS polyelastic::model)
