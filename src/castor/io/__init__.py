"""The file formats the tool writes and reads (CSV tables, JSON metadata), below every other layer."""
