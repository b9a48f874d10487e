polyelastic_module(common
  SOURCES error.cpp csv.cpp)
