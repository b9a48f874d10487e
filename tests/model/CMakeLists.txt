polyelastic_test(model SOURCES test_model.cpp DEPS polyelastic::model)
