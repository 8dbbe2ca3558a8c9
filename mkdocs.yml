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
      - Running the FMUs: using_the_fmus.md
      - "Where does my gear shimmy?": critical.md
      - "Design space and tolerances": robustness.md
      - Gear files: gear_files.md
      - "The FMUs: interface and behaviour": fmu_interface.md
      - Model card: model_card.md
      - The model: model.md
      - Elastic tyre and nose gears: tyre.md
      - Nonlinear shimmy: limit_cycles.md
      - Vehicle co-simulation: cosimulation.md
      - Validation: validation.md
      - Performance: performance.md
      - Tooling quirks: tooling.md
      - Limitations: limitations.md
      - Development: development.md
      - Reproduction of the paper: reproduction.md
  - API reference:
      - castor: api/castor.md
      - castor.spec: api/spec.md
      - castor.analysis: api/analysis.md
      - castor.build, host, cosim: api/fmu.md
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
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
