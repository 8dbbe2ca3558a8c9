"""The CSV and JSON files moved to :mod:`castor.io.csv_files`; this name re-exports them."""

from castor.io.csv_files import (OutputError, cell_text, check_output_path, number_text, plain_json, read_columns,
                                 replaced_atomically, write_columns, write_json, write_rows)

__all__ = ["number_text", "cell_text", "write_columns", "write_rows", "read_columns", "plain_json", "write_json",
           "OutputError", "check_output_path", "replaced_atomically"]
