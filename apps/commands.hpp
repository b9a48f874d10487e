#pragma once
// Each subcommand of the `polyelastic` executable registers itself here. A
// command's file only parses its options, calls one library function and
// prints; library exceptions reach main(), which turns them into exit codes.
#include <CLI/CLI.hpp>

namespace polyelastic::app {

void add_emt(CLI::App& app);
void add_fit(CLI::App& app);
void add_simulate(CLI::App& app);

}  // namespace polyelastic::app
namespace polyelastic::app { void add_invert(CLI::App& app); }
namespace polyelastic::app { void add_moduli(CLI::App& app); }
