polyelastic_test(common SOURCES test_csv.cpp test_folder_lock.cpp DEPS polyelastic::common)
