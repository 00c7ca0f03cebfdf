"""Result files: the HDF5 format, the table of result kinds, the cache, atomic writes and provenance."""
