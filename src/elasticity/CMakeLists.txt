polyelastic_module(elasticity
  SOURCES voigt.cpp emt.cpp
  DEPS polyelastic::common Eigen3::Eigen GSL::gsl)
