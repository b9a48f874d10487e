# Figures with gnuplot (run as a separate program; nothing links it).
polyelastic_module(plot
  SOURCES plot.cpp
  DEPS polyelastic::model polyelastic::elasticity polyelastic::common)
