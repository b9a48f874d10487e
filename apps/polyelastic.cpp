// polyelastic: estimate the constraint number Z_c and fabric anisotropy a_c of
// a granular packing from its elastic moduli (paper Eq. 29), and calibrate the
// model per particle shape with the embedded DEM engine.
#include <iostream>

#include "commands.hpp"
#include "polyelastic/common/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "polyelastic: microstructure (Z_c, a_c) of granular packings from their elastic moduli,\n"
      "C_ij = E* (n + m Phi Z_c)(r_ij + s_ij a_c) (Eq. 29 of \"Macro-elasticity of granular materials composed of\n"
      "polyhedral particles\"; docs/model.md). Jobs: calibrate a shape, invert measured moduli, validate a calibration.\n"
      "Run 'polyelastic <command> --help' for the options of one command."};
  app.footer(
      "Exit status: 0 done; 1 other error; 2 bad input file or option (file:line and what is wrong);\n"
      "3 numerical failure (e.g. a floppy network); 4 the output folder is in use by another polyelastic\n"
      "process (DIR/polyelastic.lock names it); 130 interrupted by Ctrl-C/SIGTERM, the same command resumes.");
  app.require_subcommand(1);
  app.set_version_flag("--version", "polyelastic 0.1.0");
  polyelastic::app::add_emt(app);
  polyelastic::app::add_invert(app);
  polyelastic::app::add_fit(app);
  polyelastic::app::add_moduli(app);
  polyelastic::app::add_validate(app);
  polyelastic::app::add_simulate(app);
  polyelastic::app::add_calibrate(app);
  polyelastic::app::add_report(app);
  polyelastic::app::add_export_vtk(app);
  polyelastic::app::add_convert(app);
  polyelastic::app::add_plot(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::RuntimeError& e) {
    return e.get_exit_code();  // a command's own status, e.g. 130 = interrupted, resumable
  } catch (const CLI::ParseError& e) {
    // CLI11 prints help (exit code 0) or the error; a bad option is status 2,
    // as the exit-status table of every --help says (CLI11's own codes, e.g.
    // 105 for a failed check, would not be).
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const polyelastic::InputError& e) {
    std::cerr << "polyelastic: input error: " << e.what() << "\n";
    return 2;
  } catch (const polyelastic::ConfigError& e) {
    std::cerr << "polyelastic: invalid option: " << e.what() << "\n";
    return 2;
  } catch (const polyelastic::FolderBusyError& e) {
    std::cerr << "polyelastic: folder in use: " << e.what() << "\n";
    return 4;  // busy: the same command can be run once the other process ends
  } catch (const polyelastic::NumericalError& e) {
    std::cerr << "polyelastic: numerical failure: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "polyelastic: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
