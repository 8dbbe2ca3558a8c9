"""Sources of the FMU slaves (pythonfmu scripts), installed as ``castor.build.slave_sources``.

These files are copied into the FMUs by `castor.build.builder`; they are
never imported from the package itself.
"""
