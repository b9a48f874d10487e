polyelastic_module(common
  SOURCES error.cpp csv.cpp folder_lock.cpp)
