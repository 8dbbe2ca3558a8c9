site_name: castor-shimmy
site_description: 3D castor shimmy dynamics (de Falco, Di Massa & Pagano 2010) as FMI 2.0 co-simulation FMUs, with fmpy stability harnesses
repo_url: https://github.com/castor-shimmy/castor-shimmy
docs_dir: docs
strict: true
theme:
  name: readthedocs
nav:
  - Home: index.md
  - User guide:
      - The FMUs and their hosts: fmu_interface.md
      - The model: model.md
      - Vehicle co-simulation: cosimulation.md
      - Reproduction of the paper: reproduction.md
  - API reference:
      - castor: api/castor.md
      - castor.analysis: api/analysis.md
      - castor.fmu: api/fmu.md
      - castor.native: api/native.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
