#pragma once
// A small reader for the project's CSV files (trajectories, measured moduli):
// optional '#' metadata lines ("# key: value" or "# key = value"), one header
// row, then data rows. Every error names the file and the line.
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace polyelastic {

struct CsvTable {
  std::string path;                               ///< as given, for messages
  std::map<std::string, std::string> metadata;    ///< from '#' lines with a key
  std::vector<std::string> header;                ///< column names, trimmed
  std::size_t header_line = 0;                    ///< 1-based line of the header (for messages)
  std::vector<std::vector<std::string>> rows;     ///< cells, trimmed
  std::vector<std::size_t> row_line;              ///< 1-based line of each row

  /// Index of a column, or nullopt.
  std::optional<std::size_t> column(const std::string& name) const;
  bool has_column(const std::string& name) const { return column(name).has_value(); }
  /// Finite number in row r, column name; throws InputError (file:line) when
  /// the column is missing or the cell is empty, not a number, or not finite.
  double number(std::size_t r, const std::string& name) const;
  /// As number(), but an empty cell or a missing column gives nullopt.
  std::optional<double> optional_number(std::size_t r, const std::string& name) const;
  /// The raw cell (empty string when the column is missing).
  std::string cell(std::size_t r, const std::string& name) const;
};

/// Reads a CSV file. Throws InputError if it cannot be opened, has no header,
/// duplicate column names, or a row whose cell count differs from the header.
CsvTable read_csv(const std::string& path);
/// Same, from text already in memory (path used for messages only).
CsvTable parse_csv(const std::string& text, const std::string& path);

/// Removes leading and trailing blanks (space, tab, CR, LF).
std::string trim(const std::string& s);

/// A double as text with 17 significant digits (%.17g), so that reading it
/// back gives the same double: for files a run resumes from or another code
/// reads (snapshots, metadata, LAMMPS dumps and data files).
std::string format_exact(double v);

/// Parses a finite double; throws InputError(file, line, "...") otherwise.
double parse_number(const std::string& text, const std::string& file, std::size_t line,
                    const std::string& what);

/// Writes text to path atomically (temporary file in the same folder, then
/// rename), so that an interrupted run never leaves a partial file.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace polyelastic
