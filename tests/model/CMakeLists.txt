polyelastic_test(model SOURCES test_model.cpp test_calibration.cpp DEPS polyelastic::model)
