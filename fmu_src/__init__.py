"""Sources of the FMU slaves (pythonfmu scripts), installed as ``castor.fmu.slave_sources``.

These files are copied into the FMUs by :mod:`castor.fmu.builder`; they are
never imported from the package itself.
"""
